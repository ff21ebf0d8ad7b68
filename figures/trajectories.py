"""The stored attractor of one cell: phase portrait with its Poincare points, time history,
amplitude spectrum and the replayed transient."""

from __future__ import annotations

import numpy as np

from .style import Axis, Output, _axis, _save, _ticks, figure, panels, set_heading


TRAJECTORY_PANELS = ("phase", "time", "spectrum", "transient")
TIME_PERIODS = 8  # forcing periods the time history shows at most (the last ones): more is a solid band


def trajectory(series: dict, backlash: float, heading: str, out: Output = Output(), evidence: str = "",
               transient: dict | None = None, capture: int | None = None, spectrum: dict | None = None,
               axes_of: dict | None = None) -> bytes:
    """The stored attractor of one cell: its phase portrait with the Poincare points, the
    time history of x_s1, with `spectrum` the amplitude spectrum of a coordinate with the
    mesh-frequency harmonics marked, with `transient` x_s1 at t = k T from t = 0 (the
    capture marked). `series`: t, x_s1, v_s1, the Poincare points px, pv and optionally the
    forcing period T (the time history then shows the last TIME_PERIODS periods, the
    spectrum all of them). `axes_of`: quantity -> Axis (x_s1, v_s1, t, f), dimensionless
    where absent. Three or four panels are laid out two by two (one row of four was too
    small to read at a page's width); one or two side by side."""
    ax_of = {k: _axis(v) for k, v in (axes_of or {}).items()}
    xa = ax_of.get("x_s1", Axis("x_s1 / D0"))
    va = ax_of.get("v_s1", Axis("v_s1 / (D0 w_n)"))
    ta = ax_of.get("t", Axis("t = w_n tau"))
    available = ("phase", "time") + (("spectrum",) if spectrum is not None else ()) + \
        (("transient",) if transient is not None else ())
    names = panels(available, out) if out.panel is None or out.panel in TRAJECTORY_PANELS else panels(available, out)
    ratios = {"phase": 1, "time": 1.4, "spectrum": 1.3, "transient": 1.4}
    if len(names) >= 3:
        fig, grid = figure(out, (10.5, 7.6), 2, 2, squeeze=False)
        for ax in grid.flat[len(names):]:
            ax.set_visible(False)
        panel = dict(zip(names, grid.flat))
    else:
        fig, axes = figure(out, (sum(3.0 * ratios[n] for n in names) + 0.6, 3.8), 1, len(names), squeeze=False,
                           gridspec_kw={"width_ratios": [ratios[n] for n in names]})
        panel = dict(zip(names, axes[0]))
    t, x, v = series["t"], series["x_s1"], series["v_s1"]
    T = series.get("T")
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
        shown, note = np.ones(len(t), dtype=bool), ""
        if T and len(t) > 1:
            total = int(np.floor((t[-1] - t[0]) / T + 1e-9))
            if total > TIME_PERIODS:
                shown, note = t >= t[-1] - TIME_PERIODS * T * (1 + 1e-9), f" (last {TIME_PERIODS} of {total} periods)"
        for d in (-backlash, backlash):
            ax.axhline(xa.factor * d, color="gray", lw=0.8, ls="--")
        if shown.any():
            ax.plot(ta(t[shown]), xa(x[shown]), "-", lw=0.7, color="#4477AA")
            # the y-range of the response (a backlash line far off left it a flat line at the top)
            lo, hi = xa(x[shown]).min(), xa(x[shown]).max()
            span = (hi - lo) or max(abs(hi), 1e-12)
            ax.set_ylim(lo - 0.08 * span, hi + 0.08 * span)
        ax.set_xlabel(ta.label + note)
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
        if len(f) > 1:  # the bin width: 1 / (periods of the FFT) in f / f_mesh
            n = int(round(1.0 / (f[1] - f[0])))
            ax.text(0.98, 0.97, f"resolution Δf = f_mesh/{n} ({n} periods, Hann window)", transform=ax.transAxes,
                    ha="right", va="top", fontsize="small", bbox={"fc": "white", "ec": "none", "alpha": 0.8})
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
