"""One stored cell as a trajectory: its class and evidence, a bounded dense series on its
attractor, its spectrum and optionally its transient replayed."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from pgtcore.vocabulary import LABEL_NAMES, NOT_COMPUTED_LABEL, attractor_name

from .common import NotComputed, OutOfGrid, nearest_index, open_study

if TYPE_CHECKING:
    from ..study import Study


TRAJECTORY_VARIABLES = ("motion", "period", "reason", "lyapunov", "lyapunov_err", "transient_periods",
                        "record_periods", "final_state", "multiplier_re", "multiplier_im", "spectral_radius",
                        "residual", "label", "orbit_distance")


def motion_name(motion: int, period: int) -> str:
    """A cell's class by the vocabulary's reader name: P<n>, quasi-periodic, chaotic, ...;
    a cell not computed yet by its reserved label's name."""
    if motion < 0:
        return LABEL_NAMES[NOT_COMPUTED_LABEL]
    return attractor_name(motion, period)


def spectrum(t: np.ndarray, values: np.ndarray, period: float, per_period: int = 64) -> dict:
    """Amplitude spectrum of a series on its attractor: resampled uniformly (`per_period`
    samples a forcing period T) over whole periods, Hann window, one-sided amplitude;
    frequency in units of the mesh frequency (harmonics at 1, 2, ...; subharmonics of a
    period-n response at k / n)."""
    n_periods = int(np.floor((t[-1] - t[0]) / period + 1e-9)) if len(t) > 1 else 0
    if n_periods < 1:
        return {"frequency": np.zeros(0), "amplitude": np.zeros(0)}
    m = n_periods * per_period
    grid = t[0] + np.arange(m) * (period / per_period)
    u = np.interp(grid, t, values)
    window = np.hanning(m)
    amp = np.abs(np.fft.rfft((u - u.mean()) * window)) * 2 / window.sum()
    freq = np.fft.rfftfreq(m, d=1.0 / per_period)  # cycles per period T: f / f_mesh
    return {"frequency": freq, "amplitude": amp}


# RK4 steps one dense_series call integrates at most: a long series is integrated piece by
# piece from where the last piece ended and decimated as it goes, so the memory of one
# request is bounded by this (~100 MB of samples and their copy, and the step table of
# pgtcore, built again for every piece), not by periods x steps per period.
TRAJECTORY_PIECE_STEPS = 1_000_000
TRAJECTORY_POINTS = 20_000  # default of the points a dense series keeps (decimated beyond)


def dense_decimated(params, state: np.ndarray, periods: int, t0: float, steps_per_period: int, max_points: int,
                    settings: dict) -> dict:
    """`pgtcore.dense_series` over `periods` from `state` at `t0`, integrated in pieces of
    at most TRAJECTORY_PIECE_STEPS steps (the same steps as one call: every period starts
    from the state the last one ended on) and kept every `stride`-th sample, so that at most
    `max_points` samples come back; the states at t0 + k T (k = 1..periods) are kept whole."""
    import pgtcore

    T = 2.0 * np.pi / params.omega
    stride = max(1, -(-periods * max(steps_per_period, 1) // max(max_points, 1)))
    per_call = max(1, TRAJECTORY_PIECE_STEPS // max(steps_per_period, 1))
    ts, ys, marks = [], [], []
    integrated = 0
    y = np.asarray(state, dtype=float)
    done = 0
    while done < periods:
        k = min(per_call, periods - done)
        start = t0 + done * T
        t, series = pgtcore.dense_series(params, y[None, :], k, t0=start, **settings)
        if done:  # every piece starts with the state the last one ended on: counted once
            t, series = t[1:], series[1:]
        keep = np.arange((-integrated) % stride, len(t), stride)
        ts.append(t[keep])
        ys.append(series[keep])
        integrated += len(t)
        at = start + T * np.arange(1, k + 1)
        idx = np.searchsorted(t, at - 1e-9 * T)
        reached = idx < len(t)
        marks.append(series[idx[reached]])
        if not reached.all() or not np.isfinite(series[-1]).all():
            break  # diverged: the kernel stopped at the bound
        y = series[idx[-1]].copy()
        done += k
        del t, series  # this piece's samples and pgtcore's tables go now (tests/physics/test_refcount.py)
    width = len(state)
    t_kept = np.concatenate(ts) if ts else np.empty(0)
    y_kept = np.concatenate(ys) if ys else np.empty((0, width))
    if len(t_kept) > max_points:  # contact switches add samples beyond the steps: thinned once more
        more = -(-len(t_kept) // max_points)
        t_kept, y_kept, stride = t_kept[::more], y_kept[::more], stride * more
    return {"t": t_kept, "series": y_kept, "marks": np.concatenate(marks) if marks else np.empty((0, width)),
            "stride": stride, "integrated": integrated}


def cell_trajectory(store: str | xr.Dataset, scan: float, x: float, y: float, periods: int = 8,
                    transient: bool = False, spectrum_of: str | None = "x_s1",
                    max_points: int = TRAJECTORY_POINTS, index: int | None = None,
                    study: Study | None = None) -> dict:
    """One stored cell (nearest grid point and scan value) as the study stored it: its class
    and the evidence for it, and a dense series on its attractor integrated from its stored
    final state (on the orbit if periodic, the end of the last record otherwise), so the
    figure shows the stored attractor, never a fresh transient.

    `transient`: also the stroboscopic transient from t = 0, replayed from the cell's initial
    state for exactly its stored `transient_periods` (the same steps as the study's run), with
    the capture point and how far the replay ends from the stored state (0 for non-periodic
    cells, the distance to the orbit for periodic ones).

    Output is bounded by `max_points`: the dense series keeps every `stride`-th sample
    (`stride` and `points_integrated` say so), the replayed transient every `stride`-th
    period of its own; the Poincare points are kept whole.

    Where the caller has them (the service's request), `index` is the scan index of `scan`
    in the store and `study` the store's Study (worker.study.Study, of the spec the store
    holds): neither is resolved nor validated again; without them they come from the store."""
    import pgtcore

    from ..study import Study

    ds = open_study(store)
    if study is None:
        study = Study.from_spec(ds.attrs["spec"])
    k = nearest_index(study.scan_values, scan, "scan") if index is None else int(index)
    xv, yv = study.spec.initial_axes()  # a sampled study: x is the sample index, y is 0
    i = nearest_index(xv, x, "x")
    j = nearest_index(yv, y, "y")
    from pgtcore.vocabulary import state_names

    cell = ds[[v for v in TRAJECTORY_VARIABLES if v in ds]].isel(scan=k, x=i, y=j).load()
    motion, period = int(cell.motion), int(cell.period)
    if motion < 0:
        raise NotComputed(f"the cell at {study.spec.scan.name} = {study.scan_values[k]:g}, x = {xv[i]:g}, "
                          f"y = {yv[j]:g} is not computed yet")
    params = study.params_at(k)
    settings = study.spec.integration.kernel_settings()
    n = params.n_planets
    T = 2.0 * np.pi / params.omega
    state = cell.final_state.values
    at = int(cell.transient_periods)
    mult = cell.multiplier_re.values + 1j * cell.multiplier_im.values
    evidence = {"motion": motion_name(motion, period), "period": period,
                "reason": pgtcore.Reason(int(cell.reason)).name.lower(), "label": int(cell.label),
                "transient_periods": at, "record_periods": int(cell.record_periods),
                "lyapunov_T": float(cell.lyapunov) * T, "lyapunov_T_err": float(cell.lyapunov_err) * T,
                "spectral_radius": float(cell.spectral_radius), "residual": float(cell.residual),
                "multipliers_abs": np.abs(mult[np.isfinite(mult)]),
                "stored": True}
    names = state_names(n)
    if spectrum_of is not None and spectrum_of not in names:
        raise OutOfGrid("coord", f"{spectrum_of} is not a state coordinate ({names[0]} .. {names[-1]})")
    empty = {c: np.empty(0) for c in names}
    out = {"scan": float(study.scan_values[k]), "x": float(xv[i]), "y": float(yv[j]), "scan_name": study.spec.scan.name,
           "omega": float(params.omega), "backlash": params.D1, **evidence, "t": np.empty(0), "x_s1": np.empty(0),
           "v_s1": np.empty(0), "states": dict(empty), "poincare": dict(empty)}
    out.update(stride=1, points_integrated=0)
    if np.isfinite(state).all():
        spp = int(study.steps_per_period()[k])
        dense = dense_decimated(params, state, periods, at * T, spp, max_points, settings)
        t, series, marks = dense["t"], dense["series"], dense["marks"]
        out.update(t=t, x_s1=series[:, 0], v_s1=series[:, n], stride=dense["stride"],
                   points_integrated=dense["integrated"],
                   states={c: series[:, m] for m, c in enumerate(names)},
                   poincare={c: marks[:, m] for m, c in enumerate(names)})
        if spectrum_of is not None:  # from the kept samples (decimated beyond max_points)
            out["spectrum"] = {"coord": spectrum_of, **spectrum(t, series[:, names.index(spectrum_of)], T)}
        if motion == pgtcore.Motion.PERIODIC and period >= 1 and len(marks) >= period:
            # the stored orbit closes on itself: P^p of the stored point, recomputed here
            back = marks[period - 1]
            out["closure"] = float(np.abs(back - state).max() / max(1.0, np.abs(state).max()))
    if transient:
        y0 = study.initial_values.cell_state(ds, i, j)
        replay = pgtcore.stroboscopic(params, y0, at, **settings)
        ok = np.isfinite(replay).all(axis=1)
        end = replay[-1] if at and ok.all() else np.full(4 * n, np.nan)
        if motion == pgtcore.Motion.PERIODIC and np.isfinite(state).all():
            cycle = np.vstack([state[None, :], pgtcore.stroboscopic(params, state[None, :], max(period - 1, 0),
                                                                    **settings)])
            distance = float(np.abs(cycle - end[None, :]).max(axis=1).min()) if np.isfinite(end).all() else np.nan
        else:
            distance = float(np.abs(end - state).max()) if np.isfinite(end).all() else np.nan
        every = max(1, -(-at // max(max_points, 1)))  # the replay is whole; what comes back is bounded
        shown = np.arange(every - 1, at, every)
        out["transient"] = {"period": shown + 1, "x_s1": replay[shown, 0], "v_s1": replay[shown, n],
                            "x_s1_0": float(y0[0, 0]), "v_s1_0": float(y0[0, n]), "stride": every}
        out["capture"] = at if motion == pgtcore.Motion.PERIODIC else None
        out["replay_distance"] = distance
    return out
