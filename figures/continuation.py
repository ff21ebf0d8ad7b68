"""Orbit continuation: the continued branches over the grid study's Poincare points with
their multipliers, and the two-parameter curves."""

from __future__ import annotations

import numpy as np

from matplotlib.lines import Line2D

from .style import Axis, Output, _axis, _save, _ticks, branch_color, figure, log_ticks, set_heading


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


def stability_runs(stable: np.ndarray) -> list[tuple[bool, int, int]]:
    """The runs of one stability along a branch as (stable, first, last) point indices, each
    run ending on the first point of the next: the two lines meet at the change of stability
    (drawn apart, they left a gap exactly there, one step wide)."""
    stable = np.asarray(stable, dtype=bool)
    if not len(stable):
        return []
    starts = [0, *(np.flatnonzero(np.diff(stable.astype(int))) + 1).tolist()]
    ends = [*starts[1:], len(stable) - 1]
    return [(bool(stable[a]), a, b) for a, b in zip(starts, ends)]


def continued_branches(grid_scan: np.ndarray, grid_values: np.ndarray, oc: dict, scan_name: "Axis | str",
                       heading: str, out: Output = Output(), y_range: str = "branches",
                       coord_axis: "Axis | str" = "x_s1 at t = kT") -> bytes:
    """Top: the grid study's Poincare points x_s1 (grey) with the continued branches on top
    (every cycle point; stable solid, unstable dashed) and the located points by type.
    Bottom: the largest |multiplier| along each branch (log), the unit circle dotted.
    y_range "branches" (default) fits the top panel to the continued branches, so that a
    chaotic grid's spread does not squeeze them (the grid points outside are counted in the
    panel); "grid" shows every grid point."""
    if y_range not in Y_RANGES:
        raise ValueError(f"y_range: one of {Y_RANGES}, got {y_range!r}")
    sa, ca = _axis(scan_name), _axis(coord_axis)
    fig, (top, bottom) = figure(out, (7, 6.2), 2, 1, sharex=True, height_ratios=(3, 2))
    top.plot(sa(grid_scan), ca(grid_values), ".", ms=1.6, color="#BBBBBB", rasterized=True, label="grid study")
    branch = oc["point_branch"]
    for b in np.unique(branch):
        sel = np.nonzero(branch == b)[0]
        color = branch_color(int(b))
        lam, stable, cyc = oc["value"][sel], oc["stable"][sel], oc["cycle_x_s1"][sel]
        for j in range(cyc.shape[1]):
            y = cyc[:, j]
            if not np.isfinite(y).any():
                continue
            for flag, a, z in stability_runs(stable):
                top.plot(sa(lam[a:z + 1]), ca(y[a:z + 1]), "-" if flag else "--", lw=1.2, color=color,
                         gid="continued-branch")
        bottom.semilogy(sa(lam), oc["spectral_radius"][sel], "-", lw=1.1, color=color,
                        label=f"branch {int(b)} (P{int(oc['branch_period'][int(b)])})")
    for kind, (marker, color) in KIND_MARKERS.items():
        sel = oc["bifurcation_type"] == kind
        if sel.any():
            top.plot(sa(oc["bifurcation_value"][sel]), ca(oc["bifurcation_state"][sel, 0]), marker, ms=6,
                     mfc="none", mew=1.4, color=color, ls="", label=kind)
            bottom.plot(sa(oc["bifurcation_value"][sel]), np.ones(int(sel.sum())), marker, ms=6, mfc="none",
                        mew=1.4, color=color, ls="")
    top.plot([], [], "-", color="#333333", label="stable")
    top.plot([], [], "--", color="#333333", label="unstable")
    limits = branch_limits(oc) if y_range == "branches" else None
    if limits is not None:
        limits = (ca.factor * limits[0], ca.factor * limits[1])
        top.set_ylim(*limits)
        finite = np.isfinite(grid_values)
        shown = ca(grid_values)
        outside = int((finite & ((shown < limits[0]) | (shown > limits[1]))).sum())
        if outside:
            top.text(0.99, 0.02, f"{outside} of {int(finite.sum())} grid points outside this range (y_range=grid)",
                     transform=top.transAxes, ha="right", va="bottom", fontsize=7, color="#777777")
    if fig.get_figwidth() < 5:  # a journal column: beside the axes the legends left the data a third
        for ax in (top, bottom):
            ax.legend(loc="best", framealpha=0.8, fontsize="small")
    else:
        top.legend(loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
        bottom.legend(loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    bottom.axhline(1.0, ls=":", color="#333333", lw=0.8)
    top.set_ylabel(ca.label)
    bottom.set_ylabel("largest |multiplier|")
    bottom.set_xlabel(sa.label)
    if len(grid_scan):
        bottom.set_xlim(sa.factor * min(grid_scan), sa.factor * max(grid_scan))
    set_heading(top, heading, out)
    for ax in (top, bottom):
        _ticks(ax)
    log_ticks(bottom.yaxis)  # after the x limits: the y view interval is final here
    return _save(fig, out)


def continued_curves(oc: dict, scan_name: "Axis | str", heading: str, out: Output = Output()) -> bytes:
    """The two-parameter curves: the scan parameter against the second one, colour by kind,
    one legend entry a kind and second parameter however many curves it has. Without a
    curve the axes say so (an empty 0-1 frame read as a curve-less result of 0 to 1)."""
    sa = _axis(scan_name)
    fig, ax = figure(out, (6, 4.5))
    names = list(oc.get("curve_parameters", []))
    entries: dict[str, str] = {}
    for c in range(len(oc["curve_type"])):
        sel = oc["curve_point_curve"] == c
        kind = str(oc["curve_type"][c])
        color = KIND_MARKERS.get(kind, (".", "#333333"))[1]
        ax.plot(sa(oc["curve_value"][sel]), oc["curve_value2"][sel], "-", color=color, lw=1.3)
        entries.setdefault(f"{kind} ({names[c]})" if c < len(names) and names[c] else kind, color)
    ax.set_xlabel(sa.label)
    ax.set_ylabel(" / ".join(sorted(set(names))) or "second parameter")
    if entries:
        ax.legend(handles=[Line2D([], [], color=c, lw=1.3, label=n) for n, c in entries.items()], frameon=False)
        _ticks(ax)
    else:
        ax.set_xticks([])
        ax.set_yticks([])
        ax.text(0.5, 0.5, "no two-parameter curve was continued\n(a located bifurcation starts one)",
                transform=ax.transAxes, ha="center", va="center", color="#555555")
    set_heading(ax, heading, out)
    return _save(fig, out)
