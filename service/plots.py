"""Figures of study queries (matplotlib, Agg), shared by the PNG/SVG/PDF endpoints and the
browser page (which draws basin maps itself from the same colours: `branch_color`).

Colours are keyed by attractor *branch* (an attractor followed along the scan), never by
the order labels appear in one slice, so one colour is one response across the whole scan.
The branch palette is Paul Tol's "muted" qualitative scheme (colour-blind safe); unbounded,
not converged (undetermined) and not computed have reserved colours outside it.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import matplotlib
import matplotlib.text

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap, to_rgb  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from worker.study import FieldError  # noqa: E402
from worker.attractors import (LABEL_DISPLAY, MOTION_NAMES, NOT_COMPUTED_LABEL, TRANSIENT_LABEL,  # noqa: E402
                               UNBOUNDED_LABEL, UNDETERMINED_LABEL, Motion, attractor_name)

PALETTE = ("#CC6677", "#332288", "#DDCC77", "#117733", "#88CCEE", "#882255", "#44AA99", "#999933", "#AA4499")
RESERVED = {label: (LABEL_DISPLAY[label], color) for label, color in
            ((NOT_COMPUTED_LABEL, "#EEEEEE"), (UNBOUNDED_LABEL, "#000000"), (UNDETERMINED_LABEL, "#8C8C8C"),
             (TRANSIENT_LABEL, "#C2A5CF"))}
UNLABELLED = "#BBBBBB"  # computed, not yet matched to a branch (a running study)
MOTION = {int(m): name for m, name in MOTION_NAMES.items()}
MOTION_COLOR = {Motion.UNDETERMINED: "#8C8C8C", Motion.PERIODIC: "#4477AA", Motion.QUASIPERIODIC: "#228833",
                Motion.CHAOTIC: "#EE6677", Motion.UNBOUNDED: "#000000"}
FORMATS = {"png": "image/png", "svg": "image/svg+xml", "pdf": "application/pdf"}

plt.rcParams.update({"font.size": 9, "axes.titlesize": 9.5, "axes.labelsize": 9, "legend.fontsize": 7.5,
                     "figure.constrained_layout.use": True, "svg.fonttype": "none", "pdf.fonttype": 42})
# svg.fonttype none / pdf.fonttype 42: text stays text (editable, searchable) in vector output


@dataclass(frozen=True)
class Output:
    """How a figure is written: format, PNG resolution, and for publication its size in
    inches (None: the figure's own), font size in points (None: 9), title on or off, and
    one panel of a multi-panel figure by name (None: all). With a size given, the figure is
    exactly that size (no tight bounding box, which would change it)."""

    fmt: str = "png"
    dpi: int = 150
    width: float | None = None
    height: float | None = None
    font_size: float | None = None
    title: bool = True
    panel: str | None = None
    physical: bool = True  # physical units where the spec gives the scales (False: dimensionless)


@dataclass(frozen=True)
class Axis:
    """An axis of a figure: its label (symbol and unit) and the factor from the stored
    (dimensionless) values to the values drawn (1: dimensionless; D0 in um for um, ...)."""

    label: str
    factor: float = 1.0

    def __call__(self, values):
        return np.asarray(values, dtype=float) * self.factor


def _axis(a: "Axis | str") -> Axis:
    return a if isinstance(a, Axis) else Axis(a)


def _fonts(out: Output) -> dict:
    if out.font_size is None:
        return {}
    f = float(out.font_size)
    return {"font.size": f, "axes.titlesize": f + 0.5, "axes.labelsize": f, "legend.fontsize": max(f - 1.5, 4),
            "xtick.labelsize": max(f - 1, 4), "ytick.labelsize": max(f - 1, 4), "legend.title_fontsize": f}


def figure(out: Output, size: tuple[float, float], *args, **kw):
    """plt.subplots at the figure's own size or the one asked for, fonts as asked for."""
    w, h = size
    if out.width is not None and out.height is None:
        h *= out.width / w
    if out.height is not None and out.width is None:
        w *= out.height / h
    with plt.rc_context(_fonts(out)):
        fig, axes = plt.subplots(*args, figsize=(out.width or w, out.height or h), **kw)
    fig._pgt_fonts = _fonts(out)  # type: ignore[attr-defined]  # applied again to text added later
    return fig, axes


def set_heading(target, text: str, out: Output, suptitle: bool = False) -> None:
    if not out.title or not text:
        return
    if suptitle:
        target.suptitle(text, fontsize=(out.font_size or 9) + 0.5)
    else:
        target.set_title(text)


def panels(names: tuple[str, ...], out: Output) -> tuple[str, ...]:
    """The panels to draw: all, or the one `out.panel` names (PanelError otherwise)."""
    if out.panel is None:
        return names
    if out.panel not in names:
        raise PanelError(out.panel, names)
    return (out.panel,)


class PanelError(FieldError):
    """A panel this figure does not have (the service answers 422 at `panel`)."""

    location = ("query",)

    def __init__(self, panel: str, names: tuple[str, ...]) -> None:
        super().__init__("panel", f"{panel!r} is not a panel of this figure; its panels: {', '.join(names)}")


def branch_color(branch: int) -> str:
    if branch < 0:
        return RESERVED.get(branch, ("", UNLABELLED))[1]
    return PALETTE[branch % len(PALETTE)]


def response_name(a: dict) -> str:
    return attractor_name(a.get("motion", -1), a.get("period", 0))


def share(fraction: float) -> str:
    """A basin share as a reader should see it: never "0 %" for an attractor that has cells."""
    if fraction is None or not np.isfinite(fraction):
        return "?"
    pct = 100 * fraction
    if pct == 0:
        return "0 %"
    if pct < 0.1:
        return "< 0.1 %"
    if pct < 10:
        return f"{pct:.1f} %"
    return f"{pct:.0f} %"


def _ticks(ax) -> None:
    # at most ~6 labels an axis (4 on a narrow one), so that they never collide
    narrow = ax.figure.get_figwidth() < 5
    ax.xaxis.set_major_locator(MaxNLocator(4 if narrow else 6))
    ax.yaxis.set_major_locator(MaxNLocator(6))


def place_legend(ax, out: Output, **kw) -> None:
    """The legend right of the axes, or below them on a narrow (journal-column) figure,
    where beside them it would leave the data no room."""
    if ax.figure.get_figwidth() < 5:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=1, frameon=False, **kw)
    else:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False, **kw)


def margins(ax, values, axis: str = "x") -> None:
    """Limits that keep the first and last values off the spines: half a step (or 3 % of
    the range) beyond each end."""
    v = np.unique(np.asarray(values, dtype=float)[np.isfinite(values)])
    if not len(v):
        return
    span = float(v[-1] - v[0])
    pad = max(0.5 * float(np.min(np.diff(v))) if len(v) > 1 else 0.0, 0.03 * span) if span > 0 else \
        0.05 * max(abs(float(v[0])), 1.0)
    (ax.set_xlim if axis == "x" else ax.set_ylim)(v[0] - pad, v[-1] + pad)


def _save(fig, out: "Output | str" = "png", dpi: int = 150) -> bytes:
    out = out if isinstance(out, Output) else Output(out, dpi)
    fonts = getattr(fig, "_pgt_fonts", {})
    if fonts:  # legends and labels made after plt.subplots: the size asked for
        size = fonts["font.size"]
        for text in fig.findobj(matplotlib.text.Text):
            if text.get_text():
                text.set_fontsize(size if text.get_fontsize() >= size - 2 else max(size - 1.5, 4))
    buf = io.BytesIO()
    exact = out.width is not None or out.height is not None
    fig.savefig(buf, format=out.fmt, dpi=out.dpi, bbox_inches=None if exact else "tight",
                metadata=None if out.fmt != "png" else {"Software": None})
    plt.close(fig)
    return buf.getvalue()


def title(what: str, scan_name: str, value: float | None = None, others: dict | None = None) -> str:
    head = f"{what} at {scan_name} = {value:g}" if value is not None else what
    if others:
        head += "\n" + ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in others.items())
    return head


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
    the 95 % intervals, e.g. `past horizon, fate of 26 exits: P1 100 % (87-100)`."""
    sets = [f for f in fates if f.get("attractor", -1) < 0]
    if not sets:
        return "past the predictability horizon"
    parts = []
    for f in sets[:2]:
        exits = sorted(f["exits"], key=lambda e: -e["share"])[:2]
        told = ", ".join(f"{e['name']} {100 * e['share']:.0f} % ({100 * e['low']:.0f}-{100 * e['high']:.0f})"
                         for e in exits) or "none seen"
        parts.append(f"fate of {f['escapes']} exits: {told}")
    return "past horizon, " + "; ".join(parts)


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


def marker_keys() -> list:
    """The marker half of the one legend: what a large and a small point mean."""
    return [Line2D([], [], ls="", marker="o", ms=6, mfc="white", mec="black", mew=1.2,
                   label="periodic orbit (its Poincare points)"),
            Line2D([], [], ls="", marker=".", ms=5, color="0.3", label="chaotic / quasi-periodic set")]


def _step(v: np.ndarray) -> float:
    return float(np.min(np.diff(v))) if len(v) > 1 else 1.0


def bifurcation(scan: np.ndarray, attractors: list[dict], scan_axis: "Axis | str", coord_axis: "Axis | str",
                heading: str, out: Output = Output(), cells: dict | None = None) -> bytes:
    """Bifurcation diagram drawn from the attractor catalogue: every attractor once at each
    scan value (its Poincare points), whatever its basin share, in the colour of its branch
    (as in the basin maps and fractions). Periodic orbits are large markers drawn on top,
    chaotic and quasi-periodic sets small dots below, so a period-1 orbit with 1 % of the
    basin stays visible beside a chaotic set with 99 %. `cells`: one initial value's own
    points instead (scan, value, motion), coloured by motion."""
    sa, ca = _axis(scan_axis), _axis(coord_axis)
    fig, ax = figure(out, (7, 4.2))
    handles: list = []
    if cells is not None:
        for m in np.unique(cells["motion"]):
            sel = cells["motion"] == m
            ax.plot(sa(cells["scan"][sel]), ca(cells["value"][sel]), ".", ms=3, color=MOTION_COLOR.get(int(m), "#BBBBBB"),
                    rasterized=True)
            handles.append(Line2D([], [], ls="", marker="o", color=MOTION_COLOR.get(int(m), "#BBBBBB"),
                                  label=MOTION.get(int(m), "?")))
        values = cells["value"]
    else:
        periodic = [a for a in attractors if a["motion"] == Motion.PERIODIC]
        clouds = [a for a in attractors if a["motion"] != Motion.PERIODIC]
        many = len(np.unique([a["scan"] for a in attractors])) > 60
        for a in clouds:
            p = a["points"][np.isfinite(a["points"])]
            ax.plot(sa(np.full(len(p), a["scan"])), ca(p), ".", ms=1.2 if many else 2.2,
                    color=branch_color(a["branch"]), alpha=0.7, rasterized=True, zorder=2)
        for a in periodic:
            p = a["points"][np.isfinite(a["points"])]
            ax.plot(sa(np.full(len(p), a["scan"])), ca(p), "o", ms=3.2 if many else 4.5, mfc=branch_color(a["branch"]),
                    mec="black", mew=0.5 if many else 0.7, zorder=3)
        first: dict[int, dict] = {}
        for a in sorted(attractors, key=lambda a: a["scan"]):
            first.setdefault(int(a["branch"]), a)
        shown = sorted(first)[:16]
        handles = [Patch(facecolor=branch_color(b), edgecolor="0.4",
                         label=(f"branch {b}: {response_name(first[b])}" if b >= 0 else "unlabelled")
                         + ("" if b < 0 else f" (from {first[b]['scan']:g})")) for b in shown]
        if len(first) > len(shown):
            handles.append(Patch(facecolor="white", edgecolor="white", label=f"... {len(first) - len(shown)} more"))
        handles += marker_keys()
        values = np.concatenate([a["points"][np.isfinite(a["points"])] for a in attractors]) if attractors else \
            np.zeros(0)
    place_legend(ax, out, handles=handles, title="colour: branch" if cells is None else "colour: motion")
    ax.set_ylabel(ca.label)
    ax.ticklabel_format(axis="y", useOffset=False)  # "+1.097" offsets hide the values
    if len(values) and np.ptp(values) < 1e-3:  # one fixed point: a readable window around it
        ax.set_ylim(ca.factor * (float(np.mean(values)) - 0.05), ca.factor * (float(np.mean(values)) + 0.05))
    ax.set_xlabel(sa.label)
    margins(ax, sa(scan))
    set_heading(ax, heading, out)
    _ticks(ax)
    return _save(fig, out)


def fractions(scan: np.ndarray, table: dict[int, np.ndarray], reserved: dict[int, np.ndarray],
              scan_axis: "Axis | str", heading: str, out: Output = Output(), errors: dict[int, np.ndarray] | None = None,
              reserved_errors: dict[int, np.ndarray] | None = None,
              names: dict[int, str] | None = None) -> bytes:
    """Basin fractions along the scan. With standard errors (the default of the service): one
    curve a branch and reserved state with a +-1 s.e. band and +-2 s.e. error bars (the
    fractions are estimates from N initial values); without: stacked bands."""
    sa = _axis(scan_axis)
    order = np.argsort(scan)
    fig, ax = figure(out, (7, 3.6))
    labels = [f"branch {b}" + (f": {names[b]}" if names and b in names else "") for b in table] + \
        [RESERVED[r][0] for r in reserved]
    stack = [table[b][order] for b in table] + [reserved[r][order] for r in reserved]
    colors = [branch_color(b) for b in table] + [RESERVED[r][1] for r in reserved]
    x = sa(scan[order])
    if errors is not None:
        errs = [errors.get(b, np.zeros_like(table[b]))[order] for b in table]
        errs += [(reserved_errors or {}).get(r, np.zeros_like(reserved[r]))[order] for r in reserved]
        for f, e, c, name in zip(stack, errs, colors, labels):
            e = np.nan_to_num(e)
            ax.fill_between(x, np.clip(f - e, 0, 1), np.clip(f + e, 0, 1), color=c, alpha=0.25, lw=0, step=None)
            ax.errorbar(x, f, yerr=2 * e, fmt="o-", ms=3, lw=1.1, capsize=2.5, elinewidth=0.8, color=c, label=name,
                        mec="black" if c == "#000000" else c)
        ax.set_ylim(-0.03, 1.03)
    elif stack:
        ax.stackplot(x, *stack, colors=colors, labels=labels, edgecolor="white", linewidth=0.3, step=None)
        ax.set_ylim(0, 1)
    margins(ax, x)
    ax.set_xlabel(sa.label)
    ax.set_ylabel("basin fraction" + (" (band: +-1 s.e., bars: +-2 s.e.)" if errors is not None else ""))
    set_heading(ax, heading, out)
    handles = [Patch(facecolor=c, edgecolor="0.4", label=n) for c, n in zip(colors, labels)][:20]
    place_legend(ax, out, handles=handles, title="colour: branch")
    _ticks(ax)
    return _save(fig, out)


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


RATE_PANELS = ("dsr", "dir", "bdir")


def rates(scan: np.ndarray, curves: dict[str, dict[int, np.ndarray]], means: dict[str, np.ndarray],
          scan_axis: "Axis | str", heading: str, out: Output = Output()) -> bytes:
    """DSR, DIR and BDIR of every branch along the scan, with the mean over initial values
    (`out.panel`: one of dsr, dir, bdir)."""
    sa = _axis(scan_axis)
    names = panels(RATE_PANELS, out)
    fig, axes = figure(out, (7, 2.1 * len(names) + 0.1), len(names), 1, sharex=True, squeeze=False)
    axes = axes[:, 0]
    order = np.argsort(scan)
    x = sa(scan[order])
    for ax, name in zip(axes, names):
        for b, c in curves.get(name, {}).items():
            ax.plot(x, c[order], "o-", ms=2.5, lw=0.8, color=branch_color(b))
        ax.plot(x, means[name][order], "-", color="black", lw=1.2)
        ax.set_ylabel(name.upper())
        ax.set_ylim(-0.03, 1.03)
        _ticks(ax)
    margins(axes[-1], x)
    bs = list(curves.get("dsr", {}))
    handles = [Line2D([], [], color="black", label="mean over initial values")]
    handles += [Line2D([], [], marker="o", color=branch_color(b), label=f"branch {b}") for b in bs[:24]]
    place_legend(axes[-1] if fig.get_figwidth() < 5 else axes[0], out, handles=handles,
                 title=f"colour: branch ({len(bs)}" + (", 24 shown)" if len(bs) > 24 else ")"))
    axes[-1].set_xlabel(sa.label)
    set_heading(axes[0], heading, out)
    return _save(fig, out)


EVENT_STYLE = {"complete": dict(marker="*", ms=11, mfc="black", ls="-"),
               "incomplete": dict(marker="*", ms=11, mfc="white", ls="--"),
               "new": dict(marker="^", ms=7, mfc="white", ls=":")}


def branches(scan: np.ndarray, nodes: list[dict], events: list[dict], scan_axis: "Axis | str", heading: str,
             out: Output = Output()) -> bytes:
    """Fig. 15-style branch diagram: every response a node at its scan value on its branch's
    lane, labelled by its motion, and the bifurcation events between lanes (complete
    bifurcations filled, incomplete hollow and dashed, new responses as triangles)."""
    sa = _axis(scan_axis)
    lanes = sorted({int(n["branch"]) for n in nodes if n["branch"] >= 0})
    row = {b: i for i, b in enumerate(lanes)}
    fig, ax = figure(out, (7.5, max(2.4, 0.45 * len(lanes) + 1.4)))
    for b in lanes:
        mine = sorted((n for n in nodes if n["branch"] == b), key=lambda n: n["scan"])
        xs = sa([n["scan"] for n in mine])
        ax.plot(xs, [row[b]] * len(xs), "-", color=branch_color(b), lw=2, alpha=0.6, zorder=1)
        ax.scatter(xs, [row[b]] * len(xs), s=28, color=branch_color(b), edgecolor="black", lw=0.5, zorder=2)
        # the response's name where it changes along the lane (P1 -> P2 at a period doubling)
        last = None
        for n, xv in zip(mine, xs):
            name = response_name(n)
            if name != last:
                ax.annotate(name, (xv, row[b]), textcoords="offset points", xytext=(0, 6), ha="center", fontsize=7)
                last = name
    seen = set()
    for e in events:
        kind = e.get("kind")
        if kind not in EVENT_STYLE:
            continue
        style = EVENT_STYLE[kind]
        b0, b1 = e.get("branch_from", -1), e.get("branch_to", -1)
        y1 = row.get(b1, row.get(b0))
        y0 = row.get(b0, y1)
        if y1 is None:
            continue
        x0, x1 = sa.factor * e.get("scan_before", e["scan"]), sa.factor * e.get("scan_after", e["scan"])
        ax.plot([x0, x1], [y0, y1], color="black", lw=1, ls=style["ls"], zorder=3)
        ax.plot([x1], [y1], marker=style["marker"], ms=style["ms"], mfc=style["mfc"], mec="black", ls="", zorder=4)
        ax.annotate(str(e.get("type", "")), (x1, y1), textcoords="offset points", xytext=(0, -12), ha="center",
                    fontsize=6.5, color="0.25")
        seen.add(kind)
    ax.set_yticks(range(len(lanes)), [f"branch {b}" for b in lanes])
    ax.set_ylim(-0.7, max(len(lanes) - 0.3, 0.7))
    ax.set_xlabel(sa.label)
    margins(ax, sa(scan))
    ax.xaxis.set_major_locator(MaxNLocator(7))
    handles = [Line2D([], [], marker=EVENT_STYLE[k]["marker"], mfc=EVENT_STYLE[k]["mfc"], mec="black", color="black",
                      ls=EVENT_STYLE[k]["ls"], label=f"{k} bifurcation" if k != "new" else "new response")
               for k in ("complete", "incomplete", "new") if k in seen]
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    set_heading(ax, heading, out)
    return _save(fig, out)


TRAJECTORY_PANELS = ("phase", "time", "spectrum", "transient")


def trajectory(series: dict, backlash: float, heading: str, out: Output = Output(), evidence: str = "",
               transient: dict | None = None, capture: int | None = None, spectrum: dict | None = None,
               axes_of: dict | None = None) -> bytes:
    """The stored attractor of one cell: its phase portrait with the Poincare points, the
    time history of x_s1, with `spectrum` the amplitude spectrum of a coordinate with the
    mesh-frequency harmonics marked, with `transient` x_s1 at t = k T from t = 0 (the
    capture marked). `series`: t, x_s1, v_s1 and the Poincare points px, pv. `axes_of`:
    quantity -> Axis (x_s1, v_s1, t, f), dimensionless where absent."""
    ax_of = {k: _axis(v) for k, v in (axes_of or {}).items()}
    xa = ax_of.get("x_s1", Axis("x_s1 / D0"))
    va = ax_of.get("v_s1", Axis("v_s1 / (D0 w_n)"))
    ta = ax_of.get("t", Axis("t = w_n tau"))
    available = ("phase", "time") + (("spectrum",) if spectrum is not None else ()) + \
        (("transient",) if transient is not None else ())
    names = panels(available, out) if out.panel is None or out.panel in TRAJECTORY_PANELS else panels(available, out)
    ratios = {"phase": 1, "time": 1.4, "spectrum": 1.3, "transient": 1.4}
    fig, axes = figure(out, (sum(3.0 * ratios[n] for n in names) + 0.6, 3.8), 1, len(names), squeeze=False,
                       gridspec_kw={"width_ratios": [ratios[n] for n in names]})
    panel = dict(zip(names, axes[0]))
    t, x, v = series["t"], series["x_s1"], series["v_s1"]
    if "phase" in panel:
        ax = panel["phase"]
        if len(x):
            ax.plot(xa(x), va(v), "-", lw=0.7, color="#4477AA")
            ax.plot(xa(series["px"]), va(series["pv"]), "o", ms=6, mfc="white", mec="#CC3311", mew=1.5,
                    label="Poincare points", zorder=3)
            # a sliver (small amplitude around the backlash) still gets a readable aspect
            span_x, span_v = np.ptp(xa(x)) or 1.0, np.ptp(va(v)) or 1.0
            ax.set_xlim(xa(x).min() - 0.08 * span_x, xa(x).max() + 0.08 * span_x)
            ax.set_ylim(va(v).min() - 0.08 * span_v, va(v).max() + 0.08 * span_v)
            ax.legend(frameon=False, loc="best")
        for d in (-backlash, backlash):
            ax.axvline(xa.factor * d, color="gray", lw=0.8, ls="--")
        ax.set_xlabel(xa.label)
        ax.set_ylabel(va.label)
    if "time" in panel:
        ax = panel["time"]
        if len(x):
            ax.plot(ta(t), xa(x), "-", lw=0.7, color="#4477AA")
        for d in (-backlash, backlash):
            ax.axhline(xa.factor * d, color="gray", lw=0.8, ls="--")
        ax.set_xlabel(ta.label)
        ax.set_ylabel(xa.label)
    if "spectrum" in panel and spectrum is not None:
        ax = panel["spectrum"]
        fa = ax_of.get("f", Axis("f / f_mesh"))
        f, amp = np.asarray(spectrum["frequency"]), np.asarray(spectrum["amplitude"])
        ax.semilogy(fa(f[1:]), np.maximum(amp[1:], 1e-12), "-", lw=0.8, color="#4477AA")
        top = f.max() if len(f) else 1.0
        for h in range(1, int(min(top, 8)) + 1):
            ax.axvline(fa.factor * h, color="#CC3311", lw=0.7, ls=":", zorder=0)
        ax.set_xlim(0, fa.factor * min(top, 8.5))
        ax.set_xlabel(fa.label + " (dotted: mesh harmonics)")
        ax.set_ylabel(f"|FFT| of {spectrum.get('coord', 'x_s1')}")
    if "transient" in panel and transient is not None:
        ax = panel["transient"]
        k = np.concatenate([[0], np.asarray(transient["period"])])
        xs = np.concatenate([[transient["x_s1_0"]], np.asarray(transient["x_s1"])])
        ax.plot(k, xa(xs), ".", ms=1.5, color="#4477AA", label="x_s1 at t = k T (replayed)")
        if capture is not None:
            ax.axvline(capture, color="#CC3311", lw=1.2, label=f"captured at period {capture}")
        for d in (-backlash, backlash):
            ax.axhline(xa.factor * d, color="gray", lw=0.8, ls="--")
        ax.set_xlabel("period k")
        ax.set_ylabel(xa.label + " (Poincare points)")
        ax.legend(frameon=False, loc="best", fontsize=8)
    for ax in panel.values():
        if ax is not panel.get("spectrum"):
            _ticks(ax)
    set_heading(fig, heading + (f"\n{evidence}" if evidence else ""), out, suptitle=True)
    return _save(fig, out)


def sections(scan: np.ndarray, crossings: dict[str, tuple[np.ndarray, np.ndarray]], scan_axis: "Axis | str",
             heading: str, out: Output = Output(), v_axis: "Axis | str" = "v_s1 / (D0 w_n) at the crossing") -> bytes:
    """Multi-section bifurcation diagram (Figs. 10b/12b): v_s1 at every crossing of Pi_s
    (x_s1 = D1) and Pi_b (x_s1 = -D1) along the scan."""
    sa, va = _axis(scan_axis), _axis(v_axis)
    fig, ax = figure(out, (7, 4))
    for (name, (where, v)), color in zip(crossings.items(), ("#117733", "#CC6677")):
        ax.plot(sa(where), va(v), ".", ms=1.6, color=color, alpha=0.8, rasterized=True)
        ax.plot([], [], "s", color=color, label=name)
    ax.set_xlabel(sa.label)
    ax.set_ylabel(va.label)
    set_heading(ax, heading, out)
    ax.legend(frameon=False)
    margins(ax, sa(scan))
    _ticks(ax)
    return _save(fig, out)


def hex_rgb(color: str) -> tuple[float, float, float]:
    return to_rgb(color)


SURVIVAL_PANELS = ("curves", "rates")


def survival(times: np.ndarray, curves: np.ndarray, scan: np.ndarray, kappa: np.ndarray, start: float,
             scan_axis: "Axis | str", heading: str, out: Output = Output(), most: int = 6) -> bytes:
    """Survival curves S(t) (share of cells not yet captured) on a log axis, one per scan
    value (at most `most`, evenly chosen among those with cells left after `start`), each
    with its fit S(start) exp(-kappa (t - start)) dashed; the scan values' kappa on the right."""
    sa = _axis(scan_axis)
    names = panels(SURVIVAL_PANELS, out)
    fig, axes = figure(out, (8.6 if len(names) == 2 else 5, 3.8), 1, len(names), squeeze=False,
                       gridspec_kw={"width_ratios": [1.5, 1][: len(names)] if len(names) == 2 else [1]})
    panel = dict(zip(names, axes[0]))
    i0 = int(np.searchsorted(times, start))
    if "curves" in panel:
        left = panel["curves"]
        at = min(i0, curves.shape[1] - 1)
        alive = np.flatnonzero(np.isfinite(curves[:, at]) & (np.nan_to_num(curves[:, at]) > 0))
        shown = alive[np.unique(np.linspace(0, len(alive) - 1, min(most, len(alive))).round().astype(int))] \
            if len(alive) else alive
        for n, k in enumerate(shown):
            color = PALETTE[n % len(PALETTE)]
            ok = np.isfinite(curves[k]) & (curves[k] > 0)
            left.step(times[ok], curves[k][ok], where="post", color=color, lw=1.2,
                      label=f"{sa.label.split(' ')[0]} = {sa.factor * scan[k]:.4g}")
            if np.isfinite(kappa[k]) and kappa[k] > 0 and i0 < len(times):
                t = times[i0:]
                left.plot(t, curves[k][i0] * np.exp(-kappa[k] * (t - times[i0])), "--", color=color, lw=0.9)
        left.set_yscale("log")
        left.axvline(start, color="gray", lw=0.8, ls=":")
        left.set_xlabel("t (periods)")
        left.set_ylabel("share of cells not yet captured, S(t)")
        if len(shown):
            left.legend(frameon=False, loc="lower left", fontsize=7)
        _ticks(left)
    if "rates" in panel:
        right = panel["rates"]
        ok = np.isfinite(kappa) & (kappa > 0)
        right.semilogy(sa(scan[ok]), kappa[ok], "o", ms=3.5, color="#332288")
        right.set_xlabel(sa.label)
        right.set_ylabel("escape rate kappa (1/period)")
        margins(right, sa(scan))
        right.xaxis.set_major_locator(MaxNLocator(5))
    set_heading(fig, heading, out, suptitle=True)
    return _save(fig, out)


def lifetime(times: np.ndarray, captured: np.ndarray, x: np.ndarray, y: np.ndarray, x_axis: "Axis | str",
             y_axis: "Axis | str", heading: str, out: Output = Output()) -> bytes:
    """Transient-lifetime map: periods before capture in log colour; cells never captured
    within their time are hatched grey (their time is a lower bound)."""
    from matplotlib.colors import LogNorm

    xa, ya = _axis(x_axis), _axis(y_axis)
    fig, ax = figure(out, (5.6, 4.4))
    shown = np.where(captured, times, np.nan).astype(float)
    finite = shown[np.isfinite(shown) & (shown > 0)]
    norm = LogNorm(vmin=max(1.0, finite.min()), vmax=max(2.0, finite.max())) if finite.size else None
    mesh = ax.pcolormesh(xa(x), ya(y), shown.T, cmap="viridis", norm=norm, shading="nearest", rasterized=True)
    left = np.where(captured, np.nan, 1.0)
    if np.isfinite(left).any():
        ax.pcolormesh(xa(x), ya(y), left.T, cmap=ListedColormap(["#BBBBBB"]), shading="nearest", hatch="//",
                      rasterized=True)
    fig.colorbar(mesh, ax=ax, label="periods before capture")
    ax.set_xlabel(xa.label)
    ax.set_ylabel(ya.label)
    ax.legend(handles=[Patch(facecolor="#BBBBBB", hatch="//", label="not captured within its time")],
              loc="upper left", bbox_to_anchor=(0, -0.14), frameon=False)
    _ticks(ax)
    set_heading(ax, heading, out)
    return _save(fig, out)


KIND_MARKERS = {"fold": ("o", "#CC3311"), "branch-point": ("s", "#EE7733"), "period-doubling": ("D", "#0077BB"),
                "neimark-sacker": ("^", "#009988"), "grazing": ("v", "#AA3377"), "contact-sequence": (".", "#555555")}


Y_RANGES = ("branches", "grid")


def branch_limits(oc: dict, margin: float = 0.12) -> tuple[float, float] | None:
    """The y-range of the continued branches' cycle points and located points, widened by
    `margin` of their span on each side (a flat branch gets a span of 5 % of its level)."""
    ys = np.concatenate([np.ravel(oc["cycle_x_s1"]), np.ravel(oc["bifurcation_state"][:, :1])])
    ys = ys[np.isfinite(ys)]
    if not ys.size:
        return None
    lo, hi = float(ys.min()), float(ys.max())
    span = max(hi - lo, 0.05 * max(abs(lo), abs(hi), 1e-3))
    return lo - margin * span, hi + margin * span


def continued_branches(grid_scan: np.ndarray, grid_values: np.ndarray, oc: dict, scan_name: str, heading: str,
                       fmt: str = "png", dpi: int = 150, y_range: str = "branches") -> bytes:
    """Top: the grid study's Poincare points x_s1 (grey) with the continued branches on top
    (every cycle point; stable solid, unstable dashed) and the located points by type.
    Bottom: the largest |multiplier| along each branch (log), the unit circle dotted.
    y_range "branches" (default) fits the top panel to the continued branches, so that a
    chaotic grid's spread does not squeeze them (the grid points outside are counted in the
    panel); "grid" shows every grid point."""
    if y_range not in Y_RANGES:
        raise ValueError(f"y_range: one of {Y_RANGES}, got {y_range!r}")
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6.2), sharex=True, height_ratios=(3, 2))
    top.plot(grid_scan, grid_values, ".", ms=1.6, color="#BBBBBB", rasterized=True, label="grid study")
    branch = oc["point_branch"]
    for b in np.unique(branch):
        sel = np.nonzero(branch == b)[0]
        color = branch_color(int(b))
        lam, stable, cyc = oc["value"][sel], oc["stable"][sel], oc["cycle_x_s1"][sel]
        for j in range(cyc.shape[1]):
            y = cyc[:, j]
            if not np.isfinite(y).any():
                continue
            for flag, ls in ((True, "-"), (False, "--")):
                yy = np.where(stable == flag, y, np.nan)
                # join a run to its neighbour so that a change of stability leaves no gap
                edge = np.nonzero(np.diff(stable.astype(int)))[0]
                for e in edge:
                    yy[e + (1 if stable[e] != flag else 0)] = y[e + (1 if stable[e] != flag else 0)]
                top.plot(lam, yy, ls, lw=1.2, color=color)
        bottom.semilogy(lam, oc["spectral_radius"][sel], "-", lw=1.1, color=color,
                        label=f"branch {int(b)} (P{int(oc['branch_period'][int(b)])})")
    for kind, (marker, color) in KIND_MARKERS.items():
        sel = oc["bifurcation_type"] == kind
        if sel.any():
            top.plot(oc["bifurcation_value"][sel], oc["bifurcation_state"][sel, 0], marker, ms=6, mfc="none",
                     mew=1.4, color=color, ls="", label=kind)
            bottom.plot(oc["bifurcation_value"][sel], np.ones(int(sel.sum())), marker, ms=6, mfc="none", mew=1.4,
                        color=color, ls="")
    top.plot([], [], "-", color="#333333", label="stable")
    top.plot([], [], "--", color="#333333", label="unstable")
    limits = branch_limits(oc) if y_range == "branches" else None
    if limits is not None:
        top.set_ylim(*limits)
        finite = np.isfinite(grid_values)
        outside = int((finite & ((grid_values < limits[0]) | (grid_values > limits[1]))).sum())
        if outside:
            top.text(0.99, 0.02, f"{outside} of {int(finite.sum())} grid points outside this range (y_range=grid)",
                     transform=top.transAxes, ha="right", va="bottom", fontsize=7, color="#777777")
    top.legend(loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    bottom.legend(loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    bottom.axhline(1.0, ls=":", color="#333333", lw=0.8)
    top.set_ylabel("x_s1 at t = kT")
    bottom.set_ylabel("largest |multiplier|")
    bottom.set_xlabel(scan_name)
    if len(grid_scan):
        bottom.set_xlim(min(grid_scan), max(grid_scan))
    top.set_title(heading)
    for ax in (top, bottom):
        _ticks(ax)
    return _save(fig, fmt, dpi)


def continued_curves(oc: dict, scan_name: str, heading: str, fmt: str = "png", dpi: int = 150) -> bytes:
    """The two-parameter curves: the scan parameter against the second one, by kind."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    names = oc.get("curve_parameters", [])
    for c in range(len(oc["curve_type"])):
        sel = oc["curve_point_curve"] == c
        kind = str(oc["curve_type"][c])
        marker, color = KIND_MARKERS.get(kind, (".", "#333333"))
        ax.plot(oc["curve_value"][sel], oc["curve_value2"][sel], "-", color=color, lw=1.3,
                label=f"{kind} ({names[c] if c < len(names) else ''})")
    ax.set_xlabel(scan_name)
    ax.set_ylabel(" / ".join(sorted(set(names))) or "second parameter")
    ax.legend(frameon=False)
    ax.set_title(heading)
    _ticks(ax)
    return _save(fig, fmt, dpi)


# -- comparing studies -------------------------------------------------------------------------
# Branch numbers belong to one study: compared figures colour by response class (fractions)
# or by study (bifurcation, basin difference), never by branch.
STUDY_STYLE = ("-", "--", ":", "-.")
STUDY_MARKER = ("o", "s", "^", "D", "v", "P", "X", "*")


def response_color(name: str, order: list[str]) -> str:
    reserved = {LABEL_DISPLAY[lab].split(" (")[0]: color for lab, (_, color) in RESERVED.items()}
    reserved["undetermined"] = RESERVED[UNDETERMINED_LABEL][1]
    if name in reserved:
        return reserved[name]
    if name == "chaotic":
        return MOTION_COLOR[Motion.CHAOTIC]
    if name == "quasi-periodic":
        return MOTION_COLOR[Motion.QUASIPERIODIC]
    periodic = [n for n in order if n.startswith("P")]
    return PALETTE[(periodic.index(name) if name in periodic else len(periodic)) % len(PALETTE)]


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
    handles = [Patch(facecolor=response_color(r, responses), edgecolor="0.4", label=r) for r in shown]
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


# -- two-parameter maps ------------------------------------------------------------------------
# The response classes of a map (worker.queries.RESPONSE_CODES: period n >= 1, -4 quasi-periodic,
# -5 chaotic, -2 unbounded, -3 undetermined, -1 not computed): periods in blues and warm
# tones (Paul Tol's bright scheme), the other classes in their motion / reserved colours
PERIOD_COLORS = {1: "#4477AA", 2: "#66CCEE", 3: "#CCBB44", 4: "#AA3377"}
LONG_PERIOD = "#332288"  # period 5 and longer, one colour (the legend names the periods present)
MAP_CLASS_COLORS = {-5: MOTION_COLOR[Motion.CHAOTIC], -4: MOTION_COLOR[Motion.QUASIPERIODIC],
                    -2: RESERVED[UNBOUNDED_LABEL][1], -3: RESERVED[UNDETERMINED_LABEL][1],
                    -1: RESERVED[NOT_COMPUTED_LABEL][1]}
MAP_CLASS_NAMES = {-5: "chaotic", -4: "quasi-periodic", -2: "unbounded", -3: "undetermined (not converged)",
                   -1: "not computed"}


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
                name = f"period {long[0]}" if len(long) == 1 else f"period {', '.join(map(str, long[:4]))}" + \
                    (", ..." if len(long) > 4 else "")
            else:
                name = f"period {c}" if c >= 1 else MAP_CLASS_NAMES[c]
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
            fig.legend(handles=handles, loc="outside right upper", frameon=False)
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
