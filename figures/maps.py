"""Two-parameter maps: the response class, coexistence or DSR of every parameter point, one
panel per initial value, with the orbit continuation's two-parameter curves over them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from pgtcore.vocabulary import (CHAOTIC_RESPONSE, NOT_COMPUTED_LABEL, QUASIPERIODIC_RESPONSE, RESPONSE_NAMES,
                                TRANSIENT_RESPONSE, UNBOUNDED_LABEL, UNDETERMINED_LABEL, Motion, name_of_response)

from .style import MOTION_COLOR, RESERVED, Axis, Output, _axis, _save, _ticks, figure, panels, plt, set_heading


# -- two-parameter maps ------------------------------------------------------------------------
# The response classes of a map (worker.queries.RESPONSE_CODES: period n >= 1, -4 quasi-periodic,
# -5 chaotic, -2 unbounded, -3 undetermined, -1 not computed): periods in blues and warm
# tones (Paul Tol's bright scheme), the other classes in their motion / reserved colours
PERIOD_COLORS = {1: "#4477AA", 2: "#66CCEE", 3: "#CCBB44", 4: "#AA3377"}
LONG_PERIOD = "#332288"  # period 5 and longer, one colour (the legend names the periods present)
MAP_CLASS_COLORS = {CHAOTIC_RESPONSE: MOTION_COLOR[Motion.CHAOTIC], QUASIPERIODIC_RESPONSE: MOTION_COLOR[Motion.QUASIPERIODIC],
                    UNBOUNDED_LABEL: RESERVED[UNBOUNDED_LABEL][1], UNDETERMINED_LABEL: RESERVED[UNDETERMINED_LABEL][1],
                    NOT_COMPUTED_LABEL: RESERVED[NOT_COMPUTED_LABEL][1]}
MAP_CLASS_NAMES = {c: name for c, name in RESPONSE_NAMES.items() if c != TRANSIENT_RESPONSE}  # the vocabulary's


def response_class_color(code: int) -> str:
    if code >= 1:
        return PERIOD_COLORS.get(int(code), LONG_PERIOD)
    return MAP_CLASS_COLORS[int(code)]


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around the values (half-way between neighbours, half a step beyond the ends)."""
    v = np.asarray(values, dtype=float)
    if len(v) == 1:
        half = 0.05 * max(abs(float(v[0])), 1e-3)
        return np.array([v[0] - half, v[0] + half])
    mid = 0.5 * (v[:-1] + v[1:])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


@dataclass(frozen=True)
class MapPanel:
    """One panel of a two-parameter map: values (scan2, scan) and what they are of."""

    values: np.ndarray
    name: str  # e.g. "x_s1 = 0, v_s1 = 0" (an initial value) or "" (one panel)


def draw_map(view: str, scan: np.ndarray, scan2: np.ndarray, panels_: list[MapPanel], scan_axis: "Axis | str",
             scan2_axis: "Axis | str", heading: str, out: Output = Output(), curves: list[dict] | None = None,
             curve_keys: tuple[str, str] = ("", "")):
    """The figure of a map view (not saved; `parameter_map` saves it): `response` (the class
    of each initial value's response: period n / quasi-periodic / chaotic / unbounded /
    undetermined, one panel per initial value), `coexistence` (distinct responses per
    parameter point) or `dsr` (DSR of mesh s1 per initial value). Two-parameter curves of
    the study's own orbit continuation are drawn over it. Returns (fig, axes)."""
    panels(("map",), out)  # one initial value's panel alone: x and y choose it (the route's query)
    sx, sy = _axis(scan_axis), _axis(scan2_axis)
    n = len(panels_)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = figure(out, (3.3 * cols + 1.6, 2.9 * rows + 0.4), rows, cols, squeeze=False, sharex=True, sharey=True)
    xe, ye = sx(_edges(scan)), sy(_edges(scan2))
    handles: list = []
    mesh = None
    if view == "response":
        present = sorted({int(c) for p in panels_ for c in np.unique(p.values)}, key=lambda c: (c < 1, abs(c)))
        index = {c: i for i, c in enumerate(present)}
        cmap = ListedColormap([response_class_color(c) for c in present])
        long = sorted(c for c in present if c >= 5)
        shown: set[str] = set()
        for c in present:
            color = response_class_color(c)
            if c >= 5:
                name = ", ".join(map(name_of_response, long[:4])) + (", ..." if len(long) > 4 else "")
            else:
                name = name_of_response(c)
            if color not in shown:
                handles.append(Patch(facecolor=color, edgecolor="#555555", linewidth=0.4, label=name))
                shown.add(color)
    for i, p in enumerate(panels_):
        ax = axes[i // cols][i % cols]
        if view == "response":
            idx = np.vectorize(index.get)(p.values).astype(float)
            mesh = ax.pcolormesh(xe, ye, idx, cmap=cmap, vmin=-0.5, vmax=len(present) - 0.5, rasterized=True)
        elif view == "coexistence":
            top = max(2, int(np.nanmax([np.nanmax(q.values) for q in panels_])))
            cmap = plt.get_cmap("YlOrRd", top + 1)
            mesh = ax.pcolormesh(xe, ye, p.values, cmap=cmap, vmin=-0.5, vmax=top + 0.5, rasterized=True)
        else:
            cmap = plt.get_cmap("viridis").with_extremes(bad=RESERVED[UNDETERMINED_LABEL][1])
            mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(p.values), cmap=cmap, vmin=0.0, vmax=1.0, rasterized=True)
        for c in curves or []:
            import matplotlib.patheffects as pe

            (line,) = ax.plot(sx(c[curve_keys[0]]), sy(c[curve_keys[1]]), color="#000000", lw=1.3,
                              path_effects=[pe.Stroke(linewidth=2.8, foreground="white"), pe.Normal()])
            if i == 0 and c["type"] not in [h.get_label() for h in handles if isinstance(h, Line2D)]:
                handles.append(Line2D([], [], color="#000000", lw=1.3, label=f"{c['type']} (continuation)"))
        ax.set_xlim(xe.min(), xe.max())
        ax.set_ylim(ye.min(), ye.max())
        if p.name and (n > 1 or out.title):
            ax.set_title(p.name)
        if i // cols == rows - 1:
            ax.set_xlabel(sx.label)
        if i % cols == 0:
            ax.set_ylabel(sy.label)
        _ticks(ax)
    for j in range(n, rows * cols):
        axes[j // cols][j % cols].set_visible(False)
    if view == "response" or (view != "response" and handles):
        if handles:
            fig.legend(handles=handles, loc="outside right center", frameon=False)  # upper: over a narrow figure's title
    if view == "coexistence" and mesh is not None:
        bar = fig.colorbar(mesh, ax=axes.ravel().tolist(), ticks=range(0, int(mesh.norm.vmax) + 1))
        bar.set_label("coexisting responses")
    elif view == "dsr" and mesh is not None:
        fig.colorbar(mesh, ax=axes.ravel().tolist()).set_label("DSR (mesh s1)")
    set_heading(fig, heading, out, suptitle=True)
    return fig, axes


def parameter_map(*args, **kw) -> bytes:
    """`draw_map`, saved in the requested format (out=)."""
    fig, _ = draw_map(*args, **kw)
    return _save(fig, kw.get("out", Output()))
