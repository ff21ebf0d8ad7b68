"""Transient chaos: survival curves with their escape rates, and the transient-lifetime map."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

from .style import PALETTE, Axis, Output, _axis, _save, _ticks, figure, log_ticks, margins, panels, set_heading


SURVIVAL_PANELS = ("curves", "rates")


def survival(times: np.ndarray, curves: np.ndarray, scan: np.ndarray, kappa: np.ndarray, start: float,
             scan_axis: "Axis | str", heading: str, out: Output = Output(), most: int = 6,
             kappa_err: np.ndarray | None = None) -> bytes:
    """Survival curves S(t) (share of cells not yet captured) on a log axis, one per scan
    value (at most `most`, evenly chosen among those with cells left after `start`), each
    with its fit S(start) exp(-kappa (t - start)) dashed; the scan values' kappa on the right,
    with +-1 standard error bars (`kappa_err`; it is ~10 %, a point alone would overstate it)."""
    sa = _axis(scan_axis)
    names = panels(SURVIVAL_PANELS, out)
    if len(names) == 2 and out.width is not None and out.width < 5:
        # a journal column: the panels one above the other (side by side each was too narrow to read)
        fig, axes = figure(out, (5, 7.2), 2, 1, squeeze=False)
        axes = axes.T
    else:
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
            # the fits are one meaning, so one entry (not one per curve, not none)
            fit = Line2D([], [], ls="--", lw=0.9, color="0.3", label="fit S(t0) exp(-kappa (t - t0))")
            left.legend(handles=[*left.get_legend_handles_labels()[0], fit], frameon=False, loc="lower left",
                        fontsize=7)
        _ticks(left)
    if "rates" in panel:
        right = panel["rates"]
        ok = np.isfinite(kappa) & (kappa > 0)
        err = None if kappa_err is None else np.nan_to_num(np.asarray(kappa_err, dtype=float)[ok])
        if err is not None:  # a bar below zero would be cut by the log axis: at most to kappa / 10
            err = np.vstack([np.minimum(err, 0.9 * kappa[ok]), err])
        right.errorbar(sa(scan[ok]), kappa[ok], yerr=err, fmt="o", ms=3.5, color="#332288", capsize=2.5,
                       elinewidth=0.8, label="kappa +- 1 s.e." if err is not None else "kappa")
        right.set_yscale("log")
        right.set_xlabel(sa.label)
        right.set_ylabel("escape rate kappa (1/period)")
        margins(right, sa(scan))
        right.xaxis.set_major_locator(MaxNLocator(5))
        if ok.any():
            log_ticks(right.yaxis)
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
