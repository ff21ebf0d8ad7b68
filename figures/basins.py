"""Basin maps (cells coloured by the branch of their attractor, its Poincare points marked),
their legends, and the sampled initial values of a basin-stability study."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from pgtcore.vocabulary import TRANSIENT_LABEL, Motion

from .style import (RESERVED, UNLABELLED, Axis, Output, _axis, _save, _ticks, branch_color, figure, marker_keys,
                    place_legend, response_name, set_heading, share)


def basin(labels: np.ndarray, x: np.ndarray, y: np.ndarray, catalogue: list[dict], points: dict[int, np.ndarray],
          x_axis: "Axis | str", y_axis: "Axis | str", heading: str, out: Output = Output(),
          fates: list[dict] | None = None) -> bytes:
    """Basin map: cells coloured by the branch of their attractor, each attractor's Poincare
    points marked in its branch's colour (periodic orbits large, clouds small) so that a
    small basin's orbit is seen next to a large chaotic set; the legend names branch,
    response and basin share, the same words as every other figure. Cells past their
    predictability horizon on a transient chaotic set have their own colour: they have no
    individual fate, and the legend gives their set's exit distribution (`fates`,
    queries.fate_sets)."""
    xa, ya = _axis(x_axis), _axis(y_axis)
    by_label = {int(a["label"]): a for a in catalogue}
    present = sorted(set(np.unique(labels).tolist()))
    colors = [color_of_label(v, by_label) for v in present]
    index = np.searchsorted(present, labels)
    fig, ax = figure(out, (5.8, 4.2))
    ax.pcolormesh(xa(x), ya(y), index.T, cmap=ListedColormap(colors), vmin=-0.5, vmax=len(present) - 0.5,
                  shading="nearest", rasterized=True)  # one image in svg/pdf, not a path per cell
    handles = [Patch(facecolor=c, edgecolor="0.4", label=legend_name(v, by_label.get(v)) if v != TRANSIENT_LABEL
                     else transient_legend(fates or [])) for v, c in zip(present, colors)]
    order = sorted(points, key=lambda v: by_label.get(v, {}).get("motion", 0) == Motion.PERIODIC)  # orbits on top
    for v in order:
        pts = points[v]
        pts = pts[np.isfinite(pts).all(axis=1)]
        if not len(pts):
            continue
        a = by_label.get(v, {})
        c = color_of_label(v, by_label)
        if a.get("motion") == Motion.PERIODIC:
            ax.plot(xa(pts[:, 0]), ya(pts[:, 1]), "o", ms=7, mfc=c, mec="black", mew=1.3, zorder=4)
        else:
            ax.plot(xa(pts[:, 0]), ya(pts[:, 1]), ".", ms=3, color=c, mec="black", mew=0.3, zorder=3)
    if points:
        handles += marker_keys()
    return _finish_cell_map(fig, ax, out, x, y, xa, ya, handles, heading)


def _finish_cell_map(fig, ax, out, x: np.ndarray, y: np.ndarray, xa, ya, handles: list, heading: str) -> bytes:
    """The end of every map of cells over the grid: half a cell's margin around the end values,
    the legend, the axes' labels, the heading, the ticks; the figure's bytes."""
    ax.set_xlim(xa.factor * (x.min() - 0.5 * _step(x)), xa.factor * (x.max() + 0.5 * _step(x)))
    ax.set_ylim(ya.factor * (y.min() - 0.5 * _step(y)), ya.factor * (y.max() + 0.5 * _step(y)))
    place_legend(ax, out, handles=handles)
    ax.set_xlabel(xa.label)
    ax.set_ylabel(ya.label)
    set_heading(ax, heading, out)
    _ticks(ax)
    return _save(fig, out)


def color_of_label(label: int, by_label: dict[int, dict]) -> str:
    a = by_label.get(label)
    if label < 0:
        return branch_color(label)
    return branch_color(int(a["branch"])) if a and a.get("branch", -1) >= 0 else UNLABELLED


def transient_legend(fates: list[dict]) -> str:
    """The legend entry of the cells past their horizon: where their sets' escapes lead, with
    the 95 % intervals, e.g. `transient chaotic set, fate of 26 exits: P1 100 % (87-100)` (the
    catalogue's name first, as in the fractions' and bifurcation diagrams' legends)."""
    sets = [f for f in fates if f.get("attractor", -1) < 0]
    if not sets:
        return RESERVED[TRANSIENT_LABEL][0]
    parts = []
    for f in sets[:2]:
        exits = sorted(f["exits"], key=lambda e: -e["share"])[:2]
        told = ", ".join(f"{e['name']} {100 * e['share']:.0f} % ({100 * e['low']:.0f}-{100 * e['high']:.0f})"
                         for e in exits) or "none seen"
        parts.append(f"fate of {f['escapes']} exits: {told}")
    return RESERVED[TRANSIENT_LABEL][0] + ", " + "; ".join(parts)


def legend_name(label: int, a: dict | None) -> str:
    """One legend entry of a basin: `branch 0: P1 (12 %)`, the reserved classes by name."""
    if label < 0:
        return RESERVED.get(label, ("?",))[0]
    if not a:
        return f"label {label}"
    who = f"branch {a['branch']}" if a.get("branch", -1) >= 0 else f"label {label} (not yet matched along the scan)"
    later = a.get("fraction_asymptotic")
    if later is not None and np.isfinite(later) and abs(later - (a.get("fraction") or 0.0)) > 5e-3:
        return f"{who}: {response_name(a)} ({share(a.get('fraction'))}; {share(later)} as t -> inf)"
    return f"{who}: {response_name(a)} ({share(a.get('fraction'))})"


def _step(v: np.ndarray) -> float:
    return float(np.min(np.diff(v))) if len(v) > 1 else 1.0


def samples(points: np.ndarray, branch: np.ndarray, x_axis: "Axis | str", y_axis: "Axis | str", heading: str,
            out: Output = Output()) -> bytes:
    """Sampled initial values projected onto two state coordinates, coloured by the branch
    of the attractor each one reaches: where in state space each basin lies."""
    xa, ya = _axis(x_axis), _axis(y_axis)
    fig, ax = figure(out, (5.8, 4.2))
    handles = []
    for b in np.unique(branch):
        sel = branch == b
        c = branch_color(int(b))
        ax.plot(xa(points[sel, 0]), ya(points[sel, 1]), "o", ms=3 if len(points) < 2000 else 1.5, color=c, alpha=0.8,
                mec="none", rasterized=True)
        name = RESERVED[int(b)][0] if int(b) in RESERVED else (f"branch {int(b)}" if b >= 0 else "unlabelled")
        handles.append(Line2D([], [], ls="", marker="o", color=c, label=f"{name} ({sel.sum()})"))
    ax.legend(handles=handles[:20], loc="upper left", bbox_to_anchor=(1.02, 1), frameon=False)
    ax.set_xlabel(xa.label)
    ax.set_ylabel(ya.label)
    set_heading(ax, heading, out)
    _ticks(ax)
    return _save(fig, out)
