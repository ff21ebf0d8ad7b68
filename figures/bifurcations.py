"""Bifurcation diagrams along the scan: from the attractor catalogue (or one initial value's
cells), the multi-section diagram (Figs. 10b/12b), and the Fig. 15-style branch diagram."""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

from pgtcore.vocabulary import Motion

from .style import (MOTION, MOTION_COLOR, RESERVED, Axis, Output, _axis, _save, _ticks, branch_color, figure, margins,
                    marker_keys, place_legend, response_name, set_heading)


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
                         # a reserved label by its catalogue name (a transient chaotic set, not "unlabelled")
                         label=(f"branch {b}: {response_name(first[b])}" if b >= 0 else
                                RESERVED.get(b, ("unlabelled",))[0])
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
