"""Orbit continuation: the continued branches over the grid study's Poincare points with
their multipliers, and the two-parameter curves."""

from __future__ import annotations

import numpy as np

from .style import _save, _ticks, branch_color, plt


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
