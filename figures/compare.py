"""Figures comparing studies: basin fractions by response class, bifurcation diagrams by
study, and the difference of two basin maps."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from pgtcore.vocabulary import NOT_COMPUTED_LABEL, TRANSIENT_LABEL, TRANSIENT_RESPONSE, response_of_name

from .basins import _finish_cell_map
from .maps import response_class_color
from .style import (PALETTE, RESERVED, UNLABELLED, Axis, Output, _axis, _save, _ticks, figure,
                    margins, place_legend, set_heading, share)


# -- comparing studies -------------------------------------------------------------------------
# Branch numbers belong to one study: compared figures colour by response class (fractions)
# or by study (bifurcation, basin difference), never by branch.
STUDY_STYLE = ("-", "--", ":", "-.")
STUDY_MARKER = ("o", "s", "^", "D", "v", "P", "X", "*")


def response_color(name: str, order: list[str] | None = None) -> str:
    """A response class's colour, the one /map gives it: periods in PERIOD_COLORS (blues
    first), chaotic and quasi-periodic in their motion colours, the reserved labels in
    theirs: the response's code by the vocabulary's table of names, whose names
    worker.queries.compare_fractions gives. The periods once took the branch palette,
    whose first colour (P1) is a pink next to the chaotic one: the two read as one."""
    code = response_of_name(str(name))
    if code is None:
        return UNLABELLED
    return RESERVED[TRANSIENT_LABEL][1] if code == TRANSIENT_RESPONSE else response_class_color(code)


def compared_fractions(scan: np.ndarray, fractions: np.ndarray, studies: list[str], responses: list[str],
                       scan_axis: "Axis | str", heading: str, out: Output = Output()) -> bytes:
    """Basin fractions of each response class along the scan, one line style and marker
    per study, one colour per response (the legend in two parts: colours, then studies)."""
    sa = _axis(scan_axis)
    fig, ax = figure(out, (7, 4.2))
    for i, _ in enumerate(studies):
        for j, r in enumerate(responses):
            f = fractions[i, j]
            ok = np.isfinite(f)
            if not ok.any() or not (f[ok] > 0).any():
                continue
            ax.plot(sa(scan[ok]), f[ok], STUDY_STYLE[i % len(STUDY_STYLE)], marker=STUDY_MARKER[i % len(STUDY_MARKER)],
                    ms=4, lw=1.3, color=response_color(r, responses), mec="black", mew=0.4)
    shown = [r for j, r in enumerate(responses) if (np.nan_to_num(fractions[:, j]) > 0).any()]
    handles = [Patch(facecolor=response_color(r, responses), edgecolor="0.4", label=str(r))
               for r in shown]
    handles += [Line2D([], [], ls=STUDY_STYLE[i % len(STUDY_STYLE)], marker=STUDY_MARKER[i % len(STUDY_MARKER)],
                       color="0.2", ms=4, label=s) for i, s in enumerate(studies)]
    place_legend(ax, out, handles=handles, title="colour: response; line: study")
    ax.set_xlabel(sa.label)
    ax.set_ylabel("basin fraction")
    ax.set_ylim(-0.03, 1.03)
    margins(ax, sa(scan))
    set_heading(ax, heading, out)
    _ticks(ax)
    return _save(fig, out)


def compared_bifurcation(points: dict[str, dict], scan: np.ndarray, scan_axis: "Axis | str",
                         coord_axis: "Axis | str", heading: str, out: Output = Output()) -> bytes:
    """Bifurcation diagrams of several studies on one axes, every attractor once: one colour
    and periodic-orbit marker per study (periodic large on top, chaotic sets small dots), so
    that where the studies agree their points coincide and where they differ both show.
    `points`: study -> {scan, value, periodic (bool)}."""
    sa, ca = _axis(scan_axis), _axis(coord_axis)
    fig, ax = figure(out, (7, 4.2))
    handles = []
    for i, (name, p) in enumerate(points.items()):
        color = PALETTE[i % len(PALETTE)]
        periodic = np.asarray(p["periodic"], dtype=bool)
        ax.plot(sa(p["scan"][~periodic]), ca(p["value"][~periodic]), ".", ms=2.2, color=color, alpha=0.6,
                rasterized=True, zorder=2)
        ax.plot(sa(p["scan"][periodic]), ca(p["value"][periodic]), STUDY_MARKER[i % len(STUDY_MARKER)],
                # each later study smaller on top: where orbits coincide every study's ring shows
                ms=max(8.0 - 3.0 * i, 2.5), mfc=color, mec="black", mew=0.5, ls="", zorder=3 + i)
        handles.append(Line2D([], [], ls="", marker=STUDY_MARKER[i % len(STUDY_MARKER)], mfc=color, mec="black",
                              ms=5, label=f"{name}: periodic orbits"))
        if (~periodic).any():
            handles.append(Line2D([], [], ls="", marker=".", color=color, ms=5,
                                  label=f"{name}: chaotic / quasi-periodic"))
    place_legend(ax, out, handles=handles, title="colour: study")
    ax.set_xlabel(sa.label)
    ax.set_ylabel(ca.label)
    ax.ticklabel_format(axis="y", useOffset=False)
    margins(ax, sa(scan))
    set_heading(ax, heading, out)
    _ticks(ax)
    return _save(fig, out)


CHANGE_COLORS = {-1: RESERVED[NOT_COMPUTED_LABEL][1], 0: "#DDDDDD", 1: "#CC3311"}


def basin_difference(change: np.ndarray, response_a: np.ndarray, response_b: np.ndarray, x: np.ndarray,
                     y: np.ndarray, names: tuple[str, str], x_axis: "Axis | str", y_axis: "Axis | str", heading: str,
                     out: Output = Output()) -> bytes:
    """The cells of one grid whose response differs between two studies (red), the same
    (light grey), not compared (a cell not computed in one); the legend counts the changes
    by what they were and became (`P1 -> chaotic: 12 cells`)."""
    xa, ya = _axis(x_axis), _axis(y_axis)
    fig, ax = figure(out, (5.8, 4.2))
    codes = [-1, 0, 1]
    ax.pcolormesh(xa(x), ya(y), (change + 1).T, cmap=ListedColormap([CHANGE_COLORS[c] for c in codes]),
                  vmin=-0.5, vmax=2.5, shading="nearest", rasterized=True,
                  # cell borders on a small grid (a lone changed cell is seen as one); none on a fine one
                  **({"edgecolors": "white", "linewidth": 0.3} if max(change.shape) <= 40 else {}))
    total = change.size
    handles = [Patch(facecolor=CHANGE_COLORS[0], edgecolor="0.4", label=f"same response ({share((change == 0).sum() / total)})"),
               Patch(facecolor=CHANGE_COLORS[1], edgecolor="0.4",
                     label=f"changed, {names[0]} -> {names[1]} ({share((change == 1).sum() / total)}):")]
    moved = change == 1
    pairs, counts = np.unique(np.char.add(np.char.add(response_a[moved].astype(str), " -> "),
                                          response_b[moved].astype(str)), return_counts=True) if moved.any() \
        else (np.zeros(0, str), np.zeros(0, int))
    for pair, n in sorted(zip(pairs, counts), key=lambda t: -t[1])[:8]:
        handles.append(Patch(facecolor="white", edgecolor="white", label=f"   {pair}: {n} cell{'s' if n != 1 else ''}"))
    if (change == -1).any():
        handles.append(Patch(facecolor=CHANGE_COLORS[-1], edgecolor="0.4", label="not computed in one"))
    return _finish_cell_map(fig, ax, out, x, y, xa, ya, handles, heading)
