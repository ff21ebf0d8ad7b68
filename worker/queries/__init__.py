"""Read-side queries on a study store (used by the service; usable from Python).

What they return as xarray objects is in the view of `api.views` (dimensions named after
what they hold: `omega`, `x_s1`, `v_s1`, ...; NetCDF-safe attrs); `open_study` gives the
readers inside this package and the service the generic axes (dims `scan`, `x`, `y`)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import xarray as xr

from api import views
from pgtcore.errors import FieldError

from ..study.sampling import fraction_error

# labels + RESERVED_OFFSET >= 0 for every label, the reserved ones (-4..-1, api's copy of
# pgtcore.vocabulary's: a query needs no Numba) first
RESERVED_OFFSET = -min(views.RESERVED_LABELS)
NO_BRANCH = -RESERVED_OFFSET - 1  # a computed label without a branch
# pgtcore.vocabulary's TRANSIENT_LABEL (a chaotic transient past its horizon), from api's copy
TRANSIENT = min(views.RESERVED_LABELS)


class OutOfGrid(FieldError, LookupError):
    """A query value outside the study's grid (the service answers 422 naming `field`)."""

    location = ("query",)


class NotComputed(LookupError):
    """Nothing is computed yet where the query looks (the service answers 409)."""


def open_study(store: str | xr.Dataset) -> xr.Dataset:
    """The store with its generic axes (dims scan, x, y; the spec decoded in attrs["spec"]),
    for code that works on any study: a store of format 4 or a view is taken back to those
    names, an older store is opened as it was written."""
    return views.unnamed(store if isinstance(store, xr.Dataset) else xr.open_zarr(store))


def dataset(store: str | xr.Dataset) -> xr.Dataset:
    """The whole study as a researcher takes it away: the view of `api.views.named` (lazy)."""
    return views.named(open_study(store))


def nearest_index(values: np.ndarray, value: float, field: str) -> int:
    """Index of the grid value nearest `value`; a value beyond half a step outside the grid
    is an error rather than silently the first or last value."""
    values = np.asarray(values, dtype=float)
    span = np.diff(np.sort(values))
    half = 0.5 * float(span.min()) if span.size and span.min() > 0 else 1e-9 * max(1.0, abs(float(values[0])))
    if value < values.min() - half or value > values.max() + half:
        raise OutOfGrid(field, f"{value:g} is outside the grid [{values.min():g}, {values.max():g}]"
                        + (f" ({len(values)} values)" if len(values) > 1 else f" (one value: {values[0]:g})"))
    return int(np.abs(values - value).argmin())


def basin(store: str | xr.Dataset, value: float) -> xr.DataArray:
    """Attractor labels over the initial-value grid at the scan value nearest `value`
    (raises OutOfGrid beyond the scan, NotComputed where no cell of that value is done).

    Dims: the grid's coordinates (e.g. x_s1, v_s1), the scan value as a scalar coordinate
    named after the scanned parameter; attrs `catalogue_json` (the attractors at this
    value, JSON records) and `partial` (1: labelled on the fly, the study is running)."""
    ds = open_study(store)
    k = nearest_index(ds.scan.values, value, "value")
    labels = ds.label.isel(scan=k).load()
    if (labels.values == -1).all():
        if not (ds.motion.isel(scan=k).values >= 0).any():
            raise NotComputed(f"no cell at scan value {float(ds.scan.values[k]):g} is computed yet")
        labels, records = _label_on_the_fly(ds, k)  # a running study: computed, not labelled yet
        partial = 1
    else:
        records, partial = catalogue(ds, k).to_dict("records"), 0
    labels.attrs = {**labels.attrs, **views.flags(views.RESERVED_LABELS)}
    labels.attrs.update({"catalogue_json": json.dumps(views.jsonable(records)), "partial": partial,
                         "fates_json": json.dumps(views.jsonable(fate_sets(ds, k)))})
    return views.named_array(labels, views.axis_names(ds))


def fate_sets(store: str | xr.Dataset, scan_index: int | None = None) -> list[dict]:
    """The chaotic sets of the cells past their predictability horizon (one scan value, or
    all), each with its cells, followed cells, escapes, the chaotic attractor it is (or -1:
    transient) and its exit distribution: one record per destination with `label`, `name`
    (P1, unbounded, ...), `count`, `share` and its 95 % Wilson interval `low`, `high`."""
    ds = open_study(store)
    if "fate_set_scan" not in ds:
        return []
    names = _attractor_names(ds)
    out = []
    for i in np.flatnonzero(ds.fate_set_scan.values == scan_index if scan_index is not None
                            else np.ones(ds.sizes.get("fate_set", 0), dtype=bool)):
        k = int(ds.fate_set_scan.values[i])
        rows = np.flatnonzero(ds.fate_exit_set.values == i)
        out.append({"set": int(i), "scan_index": k, "scan": float(ds.scan.values[k]),
                    "cells": int(ds.fate_set_cells.values[i]), "followed": int(ds.fate_set_followed.values[i]),
                    "escapes": int(ds.fate_set_escapes.values[i]), "censored": int(ds.fate_set_censored.values[i]),
                    "attractor": int(ds.fate_set_attractor.values[i]),
                    **{key: float(ds[f"fate_set_{key}"].values[i]) if f"fate_set_{key}" in ds else None
                       for key in ("escape_rate", "escape_rate_err", "escape_rate_bound", "exposure")},
                    "exits": [{"label": int(ds.fate_exit_label.values[r]),
                               "name": names.get((k, int(ds.fate_exit_label.values[r])),
                                                 views.RESERVED_LABELS.get(int(ds.fate_exit_label.values[r]), "?")),
                               "count": int(ds.fate_exit_count.values[r]), "share": float(ds.fate_exit_share.values[r]),
                               "low": float(ds.fate_exit_share_low.values[r]),
                               "high": float(ds.fate_exit_share_high.values[r])} for r in rows]})
    return out


def fractions_at(store: str | xr.Dataset, periods: float) -> pd.DataFrame:
    """Basin fractions at a finite time of `periods` periods, what a brute force run that
    long would find, with standard errors: the predictable cells on their labels once
    captured, the cells past their predictability horizon on their chaotic set with
    probability exp(-kappa (T - entry)) (the set's escape rate) and else through its exit
    distribution (attractors.fractions_at). One row per scan value and destination (label,
    name), and per scan value the share not yet on an attractor at T (label -4: on a chaotic
    set, or a periodic cell captured only after T). A
    store without fate_entry (format 5) has no escape rate per set: refused."""
    from ..attractors import fractions_at as at_time, resolve_fates

    if not np.isfinite(periods) or periods < 0:
        raise FieldError("at_periods", f"must be a finite number of periods >= 0, got {periods!r}")
    ds = open_study(store)
    if "fate_entry" not in ds or "fate_set_scan" not in ds:
        raise ValueError("this store has no escape rates per chaotic set (they come with the labels of a store "
                         "of format 6 on): recompute the study for fractions at a finite time")
    names = _attractor_names(ds)
    rows = []
    for k in range(ds.sizes["scan"]):
        cut = {v: ds[v].isel(scan=k).values.ravel() for v in ("label", "exit_label", "fate", "motion", "reason",
                                                              "transient_periods", "fate_entry")}
        boxes = ds.chaos_box.isel(scan=k).values.reshape(-1, 4).astype(float)
        # the labels before the fates were resolved: a followed cell's own destination
        before = np.where(cut["exit_label"] != -1, cut["exit_label"], cut["label"])
        labels, _, sets = resolve_fates(before, cut["fate"], boxes, cut["motion"], k,
                                        times=cut["transient_periods"], entry=cut["fate_entry"],
                                        reason=cut["reason"])
        targets = sorted({int(lab) for (scan, lab) in names if scan == k}) + [-2, -3]
        f, err, on_set, on_set_err = at_time(labels, sets, targets, float(periods), cut["transient_periods"],
                                             cut["fate_entry"], cut["motion"])
        value = float(ds.scan.values[k])
        for target, fi, ei in zip(targets + [-4], list(f) + [on_set], list(err) + [on_set_err]):
            name = "not yet on an attractor" if target == -4 else \
                names.get((k, target), views.RESERVED_LABELS.get(target, "?"))
            rows.append({"scan_index": k, "scan": value, "label": target, "name": name, "fraction": fi,
                         "fraction_err": ei})
    return pd.DataFrame(rows, columns=["scan_index", "scan", "label", "name", "fraction", "fraction_err"])


def fate_exits(store: str | xr.Dataset) -> pd.DataFrame:
    """The exit distributions of every chaotic set, one row per (set, destination)."""
    rows = [{"set": s["set"], "scan_index": s["scan_index"], "scan": s["scan"], "set_cells": s["cells"],
             "escapes": s["escapes"], **e} for s in fate_sets(store) for e in s["exits"]]
    return pd.DataFrame(rows, columns=["set", "scan_index", "scan", "set_cells", "escapes", "label", "name", "count",
                                       "share", "low", "high"])


def _attractor_names(ds: xr.Dataset) -> dict[tuple[int, int], str]:
    if "attractor_scan" not in ds:
        return {}
    from pgtcore.vocabulary import attractor_name

    return {(int(k), int(lab)): attractor_name(int(m), int(p)) for k, lab, m, p in
            zip(ds.attractor_scan.values, ds.attractor_label.values, ds.attractor_motion.values,
                ds.attractor_period.values)}


def basin_catalogue(labels: xr.DataArray) -> list[dict]:
    """The catalogue records a `basin` result carries."""
    return json.loads(labels.attrs.get("catalogue_json", "[]"))


def _label_on_the_fly(ds: xr.Dataset, k: int) -> tuple[xr.DataArray, list[dict]]:
    from ..attractors import label_cells

    cut = ds.isel(scan=k)[["poincare", "period", "motion", "dsr"]].load()
    nx, ny = cut.sizes["x"], cut.sizes["y"]
    computed = cut.motion.values.ravel() >= 0
    values = np.full(nx * ny, -1, dtype=np.int32)
    records = []
    if computed.any():
        pts = cut.poincare.values.reshape(nx * ny, *cut.poincare.shape[2:])
        lab, cat = label_cells(pts[computed], cut.period.values.ravel()[computed], cut.motion.values.ravel()[computed],
                               cut.dsr.values.ravel()[computed])
        values[computed] = lab
        records = [{"label": a.label, "branch": -1, "motion": a.motion, "period": a.period,
                    "fraction": a.cells / (nx * ny), "dsr": a.dsr} for a in cat]
    out = xr.DataArray(values.reshape(nx, ny), dims=("x", "y"), coords={"x": cut.x, "y": cut.y, "scan": cut.scan},
                       name="label", attrs=dict(ds.label.attrs))
    return out, records


def catalogue(store: str | xr.Dataset, scan_index: int) -> pd.DataFrame:
    ds = open_study(store)
    if "attractor_scan" not in ds:
        return pd.DataFrame()
    sel = ds.attractor_scan.values == scan_index
    names = ["label", "branch", "response", "motion", "period", "fraction", "fraction_err", "fraction_asymptotic",
             "fraction_asymptotic_err", "dsr", "lyapunov", "spectral_radius", "grazing", "continues"]
    return pd.DataFrame({n: ds[f"attractor_{n}"].values[sel] for n in names if f"attractor_{n}" in ds})


def bifurcation(store: str | xr.Dataset, coord: str = "x_s1", x: float | None = None,
                y: float | None = None) -> xr.DataArray:
    """Poincare points of `coord` along the scan axis, for all initial values or the one
    nearest (x, y) (lazy; dims named as in the view: e.g. omega, x_s1, v_s1, record)."""
    ds = open_study(store)
    pts = ds.poincare.sel(coord=coord)
    if x is not None:
        pts = pts.sel(x=x, method="nearest")
    if y is not None:
        pts = pts.sel(y=y, method="nearest")
    if "record" not in pts.coords:
        pts = pts.assign_coords(record=np.arange(pts.sizes["record"]))
    return views.named_array(pts, views.axis_names(ds))


def sections(store: str | xr.Dataset, section: int | None = None) -> pd.DataFrame:
    """Every stored crossing of Pi_s (section +1, x_s1 = D1) and Pi_b (-1, x_s1 = -D1):
    scan value, cell, period in the record, phase t/T and v_s1 (Figs. 10b/12b)."""
    ds = open_study(store)
    if "sections" not in ds:
        return pd.DataFrame(columns=["scan", "x", "y", "section", "period", "phase", "v_s1"])
    sec = ds.sections.values  # (scan, x, y, section, field)
    idx = np.nonzero(np.isfinite(sec[..., 0]))
    rows = sec[idx]
    frame = pd.DataFrame({"scan": ds.scan.values[idx[0]], "x": ds.x.values[idx[1]], "y": ds.y.values[idx[2]],
                          "section": rows[:, 0].astype(int), "period": rows[:, 1].astype(int), "phase": rows[:, 2],
                          "v_s1": rows[:, 3]})
    return frame if section is None else frame[frame.section == section].reset_index(drop=True)


def dsr_curve(store: str | xr.Dataset) -> xr.DataArray:
    """Mean DSR of every attractor branch along the scan (NaN where the branch is absent)."""
    ds = open_study(store)
    branches = np.unique(ds.attractor_branch.values)
    curve = np.full((len(branches), ds.sizes["scan"]), np.nan)
    index = {b: i for i, b in enumerate(branches)}
    for k, b, d in zip(ds.attractor_scan.values, ds.attractor_branch.values, ds.attractor_dsr.values):
        curve[index[b], k] = d
    out = xr.DataArray(curve, dims=("branch", "scan"), coords={"branch": branches, "scan": ds.scan}, name="dsr",
                       attrs={"long_name": "mean DSR of the branch's cells (mesh s1)"})
    return views.named_array(out, views.axis_names(ds))


EVENT_COLUMNS = ["scan", "scan_before", "scan_after", "kind", "type", "branch_from", "branch_to", "response_from",
                 "response_to", "fraction", "basin_share", "detail"]


def events(store: str | xr.Dataset, include_basin_changes: bool = False) -> pd.DataFrame:
    """Bifurcation events along the scan (complete, incomplete, new); basin changes between
    persisting attractors (no bifurcation) only on request."""
    ds = open_study(store)
    if "event_scan" not in ds:
        return pd.DataFrame(columns=EVENT_COLUMNS)
    k = ds.event_scan.values
    frame = pd.DataFrame({"scan": ds.scan.values[k] if len(k) else []})
    for name, var in (("scan_before", "event_scan_before"), ("scan_after", "event_scan_after"), ("kind", "event_kind"),
                      ("type", "event_type"), ("branch_from", "event_from"), ("branch_to", "event_to"),
                      ("response_from", "event_response_from"), ("response_to", "event_response_to"),
                      ("fraction", "event_fraction"), ("basin_share", "event_basin_share"),
                      ("detail", "event_detail")):
        if var in ds:
            frame[name] = ds[var].values
    if not include_basin_changes and "kind" in frame:
        frame = frame[frame.kind != "basin-change"].reset_index(drop=True)
    return frame


TRAJECTORY_VARIABLES = ("motion", "period", "reason", "lyapunov", "lyapunov_err", "transient_periods",
                        "record_periods", "final_state", "multiplier_re", "multiplier_im", "spectral_radius",
                        "residual", "label", "orbit_distance")


def motion_name(motion: int, period: int) -> str:
    import pgtcore

    if motion < 0:
        return "not computed"
    return f"period-{period}" if motion == pgtcore.Motion.PERIODIC else pgtcore.Motion(motion).name.lower()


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
                    max_points: int = TRAJECTORY_POINTS) -> dict:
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
    period of its own; the Poincare points are kept whole."""
    import pgtcore

    from ..study import Study

    ds = open_study(store)
    study = Study.from_spec(ds.attrs["spec"])
    k = nearest_index(study.scan_values, scan, "scan")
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


# -- figure data (the service's plots and the page draw from these) ---------------------------
def attractor_points(store: str | xr.Dataset, k: int, x_coord: str, y_coord: str) -> dict[int, np.ndarray]:
    """Poincare points of every attractor at scan index `k` in the plane of two stored
    coordinates (e.g. the basin map's axes x_s1, v_s1): label -> (points, 2)."""
    ds = open_study(store)
    if "attractor_points" not in ds or x_coord not in ds.coord.values or y_coord not in ds.coord.values:
        return {}
    sel = np.nonzero(ds.attractor_scan.values == k)[0]
    if not len(sel):
        return {}
    pts = ds.attractor_points.isel(attractor=sel).sel(coord=[x_coord, y_coord]).values
    return {int(lab): pts[i] for i, lab in enumerate(ds.attractor_label.values[sel])}


def branch_of_labels(ds: xr.Dataset) -> np.ndarray:
    """(scan, label + RESERVED_OFFSET) -> branch lookup: columns 0..3 are the reserved labels
    -4..-1 (their own codes); NO_BRANCH where a computed label has no branch."""
    labels = ds.attractor_label.values if "attractor_label" in ds else np.zeros(0, int)
    top = int(labels.max()) + 1 if len(labels) else 0
    table = np.full((ds.sizes["scan"], top + RESERVED_OFFSET), NO_BRANCH, dtype=np.int32)
    table[:, :RESERVED_OFFSET] = np.arange(-RESERVED_OFFSET, 0)
    if len(labels):
        table[ds.attractor_scan.values, labels + RESERVED_OFFSET] = ds.attractor_branch.values
    return table


def branch_at(table: np.ndarray, k: int, labels: np.ndarray | int) -> np.ndarray:
    """The branches of `labels` at scan index k (reserved labels map to themselves)."""
    col = np.asarray(labels) + RESERVED_OFFSET
    return np.where(col < table.shape[1], table[k, np.clip(col, 0, table.shape[1] - 1)], NO_BRANCH)


def attractor_diagram(store: str | xr.Dataset, coord: str = "x_s1") -> list[dict]:
    """Every catalogued attractor at every scan value with its Poincare points of `coord`
    (one row each: scan, label, branch, response, motion, period, fraction, points): what
    the bifurcation figure draws, each attractor once whatever its basin share."""
    ds = open_study(store)
    if coord not in ds.coord.values:
        raise OutOfGrid("coord", f"{coord} is not stored (stored: {', '.join(map(str, ds.coord.values))})")
    if "attractor_scan" not in ds:
        return []
    k = ds.attractor_scan.values
    points = ds.attractor_points.sel(coord=coord).values
    scan = ds.scan.values
    rows = []
    for i in range(len(k)):
        rows.append({"scan": float(scan[k[i]]), "label": int(ds.attractor_label.values[i]),
                     "branch": int(ds.attractor_branch.values[i]), "response": int(ds.attractor_response.values[i]),
                     "motion": int(ds.attractor_motion.values[i]), "period": int(ds.attractor_period.values[i]),
                     "fraction": float(ds.attractor_fraction.values[i]), "points": points[i]})
    return rows


def coloured_bifurcation(store: str | xr.Dataset, coord: str = "x_s1", per_response: int = 6) -> dict:
    """Poincare points along the scan with each point's branch and motion class: per scan
    value and label at most `per_response` cells (cells on one attractor share its points,
    so this draws every response without loading every cell of a large study)."""
    ds = open_study(store)
    if coord not in ds.coord.values:
        raise OutOfGrid("coord", f"{coord} is not stored (stored: {', '.join(map(str, ds.coord.values))})")
    table = branch_of_labels(ds)
    xs, ys, bs, ms = [], [], [], []
    scan = ds.scan.values
    labels_all = ds.label.values
    motion_all = ds.motion.values
    for k in range(ds.sizes["scan"]):
        lab = labels_all[k].ravel()
        mot = motion_all[k].ravel()
        if not (mot >= 0).any():
            continue
        pick = []
        for v in np.unique(lab[mot >= 0]):
            pick.extend(np.nonzero((lab == v) & (mot >= 0))[0][:per_response].tolist())
        pick = np.array(sorted(pick))
        nx, ny = labels_all.shape[1:]
        pts = ds.poincare.isel(scan=k).sel(coord=coord).values.reshape(nx * ny, -1)[pick]
        branch = branch_at(table, k, lab[pick])
        n = pts.shape[1]
        xs.append(np.full(pts.size, scan[k]))
        ys.append(pts.ravel())
        bs.append(np.repeat(branch, n))
        ms.append(np.repeat(mot[pick], n))
    cat = lambda parts, dt: np.concatenate(parts).astype(dt) if parts else np.zeros(0, dt)  # noqa: E731
    x, y, b, m = cat(xs, float), cat(ys, float), cat(bs, int), cat(ms, int)
    ok = np.isfinite(y)
    return {"scan": x[ok], "value": y[ok], "branch": b[ok], "motion": m[ok], "coord": coord}


def fractions(store: str | xr.Dataset) -> dict:
    """Basin fraction of every branch along the scan, and of the reserved labels
    (unbounded -2, not converged -3, not computed -1), from the stored labels."""
    ds = open_study(store)
    s = ds.sizes["scan"]
    table = branch_of_labels(ds)
    labels = ds.label.values.reshape(s, -1)
    # a grid's fractions are over all its cells (a running study shows its "not computed"
    # share); a sampled study's over the N samples each scan value computed, not the capacity
    cells, counted = _study_of(ds).initial_values.counted(labels)
    per = np.maximum(cells, 1)
    branches: dict[int, np.ndarray] = {}
    counted = tuple(counted) + ((TRANSIENT,) if (labels == TRANSIENT).any() else ())
    reserved = {r: (labels == r).sum(axis=1) / per for r in counted}
    for k in range(s):
        counts = np.bincount(labels[k][labels[k] >= 0])
        for lab in np.nonzero(counts)[0]:
            b = int(branch_at(table, k, lab))
            if b < 0:
                continue
            branches.setdefault(b, np.zeros(s))[k] += counts[lab] / per[k]
    n = np.where(cells > 0, cells, 0)

    def err(f: np.ndarray) -> np.ndarray:
        return fraction_error(f * n, n)

    out = {"scan": ds.scan.values, "branches": dict(sorted(branches.items())), "reserved": reserved, "n": n,
           "branches_err": {b: err(f) for b, f in sorted(branches.items())},
           "reserved_err": {r: err(f) for r, f in reserved.items()}}
    out.update(asymptotic_fractions(ds))
    return out


def asymptotic_fractions(ds: xr.Dataset) -> dict:
    """Basin fractions as t -> infinity per branch and reserved class (unbounded,
    undetermined), with standard errors: each branch's predictable cells plus the cells of
    every transient chaotic set times the set's exit share to it (docs/model.md, fates).
    Empty for a study not labelled yet."""
    if "attractor_fraction_asymptotic" not in ds:
        return {}
    s = ds.sizes["scan"]
    branches: dict[int, np.ndarray] = {}
    variance: dict[int, np.ndarray] = {}
    for k, b, f, e in zip(ds.attractor_scan.values, ds.attractor_branch.values,
                          ds.attractor_fraction_asymptotic.values, ds.attractor_fraction_asymptotic_err.values):
        if b < 0 or not np.isfinite(f):
            continue
        branches.setdefault(int(b), np.zeros(s))[k] += f
        variance.setdefault(int(b), np.zeros(s))[k] += e * e  # attractors of one branch at one value: rare
    reserved = {-2: ds.unbounded_fraction_asymptotic.values, -3: ds.undetermined_fraction_asymptotic.values}
    reserved_err = {-2: ds.unbounded_fraction_asymptotic_err.values, -3: ds.undetermined_fraction_asymptotic_err.values}
    return {"branches_asymptotic": dict(sorted(branches.items())),
            "branches_asymptotic_err": {b: np.sqrt(v) for b, v in sorted(variance.items())},
            "reserved_asymptotic": reserved, "reserved_asymptotic_err": reserved_err}


def _study_of(ds: xr.Dataset):
    from ..study import Study

    return Study.from_spec(ds.attrs["spec"])


def basin_stability(store: str | xr.Dataset) -> pd.DataFrame:
    """Basin stability along the scan: per scan value the fraction of the initial values
    (samples, or grid cells) that reach each attractor, with its standard error
    sqrt(S (1 - S) / N) and N, and the reserved classes (unbounded, undetermined); for a
    sampled study also why it stopped (n, target, budget)."""
    ds = open_study(store)
    columns = ["scan_index", "scan", "label", "branch", "response", "motion", "period", "fraction", "fraction_err", "n",
               "fraction_asymptotic", "fraction_asymptotic_err"]
    if "attractor_scan" not in ds or "n_computed" not in ds:
        return pd.DataFrame(columns=columns)
    k = ds.attractor_scan.values
    n = ds.n_computed.values
    frame = pd.DataFrame({"scan_index": k, "scan": ds.scan.values[k], "label": ds.attractor_label.values,
                          "branch": ds.attractor_branch.values, "response": ds.attractor_response.values,
                          "motion": ds.attractor_motion.values, "period": ds.attractor_period.values,
                          "fraction": ds.attractor_fraction.values,
                          "fraction_err": ds.attractor_fraction_err.values if "attractor_fraction_err" in ds
                          else fraction_error(ds.attractor_fraction.values * n[k], n[k]), "n": n[k]})
    asymptotic = "attractor_fraction_asymptotic" in ds
    if asymptotic:
        frame["fraction_asymptotic"] = ds.attractor_fraction_asymptotic.values
        frame["fraction_asymptotic_err"] = ds.attractor_fraction_asymptotic_err.values
    rows = [frame]
    for label, var, motion, after in ((-2, "n_unbounded", 4, "unbounded_fraction_asymptotic"),
                                      (-3, "n_undetermined", 0, "undetermined_fraction_asymptotic"),
                                      (TRANSIENT, "n_past_horizon", 0, None)):
        if var in ds:
            c = ds[var].values
            later = ds[after].values if after and after in ds else np.zeros(len(c))
            keep = (c > 0) | (np.nan_to_num(later) > 0)
            idx = np.nonzero(keep)[0]
            part = pd.DataFrame({"scan_index": idx, "scan": ds.scan.values[idx], "label": label, "branch": -1,
                                 "response": -1, "motion": motion, "period": 0,
                                 "fraction": c[idx] / np.maximum(n[idx], 1),
                                 "fraction_err": fraction_error(c[idx], n[idx]), "n": n[idx]})
            if asymptotic:  # a transient's cells all leave it: none is on it as t -> infinity
                part["fraction_asymptotic"] = later[idx]
                part["fraction_asymptotic_err"] = ds[f"{after}_err"].values[idx] if after else 0.0
            rows.append(part)
    out = pd.concat(rows, ignore_index=True).sort_values(["scan_index", "label"], kind="stable").reset_index(drop=True)
    if "sample_stop" in ds:
        out["stop"] = ds.sample_stop.values[out.scan_index.values]
    return out


def sampled_states(store: str | xr.Dataset, value: float, coords: list[str] | None = None,
                   label: int | None = None, branch: int | None = None) -> pd.DataFrame:
    """The initial states of the computed samples at the scan value nearest `value`, with each
    one's label and branch, optionally only those of one attractor (`label`) or branch: where
    in state space its basin lies. `coords` picks state coordinates (default: all 4N), e.g.
    two for a projection. A grid study answers with its cells' initial states (x-major)."""
    ds = open_study(store)
    k = nearest_index(ds.scan.values, value, "value")
    if "initial_state" in ds:
        states = ds.initial_state.values
    else:
        from ..study import Study

        study = Study.from_spec(ds.attrs["spec"])
        _, nx, ny = study.shape
        states = study.initial_states(slice(0, nx), slice(0, ny))
    from pgtcore.vocabulary import state_names  # pgtcore (and Numba) only where a query needs it

    names = state_names(states.shape[1] // 4)
    coords = list(coords) if coords else names
    for c in coords:
        if c not in names:
            raise OutOfGrid("coords", f"{c} is not a state coordinate ({names[0]} .. {names[-1]})")
    labels = ds.label.isel(scan=k).values.reshape(-1)
    if (labels == -1).all():
        raise NotComputed(f"no initial value at scan value {float(ds.scan.values[k]):g} is labelled yet")
    table = branch_of_labels(ds)
    branches = np.where(labels >= 0, branch_at(table, k, labels), labels)
    keep = labels != -1
    if label is not None:
        keep &= labels == label
    if branch is not None:
        keep &= branches == branch
    idx = np.nonzero(keep)[0]
    frame = pd.DataFrame({"sample": idx, "label": labels[idx], "branch": branches[idx]})
    for c in coords:
        frame[c] = states[idx, names.index(c)]
    frame.attrs["scan"] = float(ds.scan.values[k])
    return frame


def rate_curves(store: str | xr.Dataset) -> dict:
    """DSR, DIR and BDIR of mesh s1 per branch along the scan (mean over the branch's
    cells) and their means over all computed initial values."""
    ds = open_study(store)
    s = ds.sizes["scan"]
    table = branch_of_labels(ds)
    labels = ds.label.values.reshape(s, -1)
    out: dict = {"scan": ds.scan.values, "branches": {}, "mean": {}}
    for name in ("dsr", "dir", "bdir"):
        values = ds[name].values.reshape(s, -1)
        out["mean"][name] = np.array([np.nanmean(r) if np.isfinite(r).any() else np.nan for r in values])
        curves: dict[int, np.ndarray] = {}
        for k in range(s):
            for lab in np.unique(labels[k][labels[k] >= 0]):
                b = int(branch_at(table, k, lab))
                if b >= 0:
                    row = values[k][labels[k] == lab]
                    curves.setdefault(b, np.full(s, np.nan))[k] = np.nanmean(row) if np.isfinite(row).any() else np.nan
        out["branches"][name] = dict(sorted(curves.items()))
    return out


def branch_nodes(store: str | xr.Dataset) -> list[dict]:
    """The catalogue as nodes of the branch diagram: one per response and scan value."""
    ds = open_study(store)
    if "attractor_scan" not in ds:
        return []
    k = ds.attractor_scan.values
    frame = pd.DataFrame({"scan": ds.scan.values[k], "branch": ds.attractor_branch.values,
                          "response": ds.attractor_response.values, "motion": ds.attractor_motion.values,
                          "period": ds.attractor_period.values, "fraction": ds.attractor_fraction.values})
    if "attractor_fraction_err" in ds:
        frame["fraction_err"] = ds.attractor_fraction_err.values
    return frame.to_dict("records")


def catalogue_table(store: str | xr.Dataset) -> pd.DataFrame:
    """The whole attractor catalogue, one row per attractor and scan value (with the value),
    `kind` "attractor"; then one row per scan value whose cells escaped from chaos after
    probe_start, `kind` "transient chaotic set" (a chaotic saddle found on the way: no
    attractor, no label), with its escape rate and the share of cells it still held at the
    budget (`fraction`: the cells left TRANSIENT)."""
    ds = open_study(store)
    if "attractor_scan" not in ds:
        return pd.DataFrame()
    k = ds.attractor_scan.values
    name = ds.attrs.get("spec", {}).get("scan", {}).get("name", "scan")
    frame = pd.DataFrame({"scan_index": k, name: ds.scan.values[k]})
    frame["kind"] = "attractor"
    for n in ("label", "branch", "response", "motion", "period", "fraction", "fraction_err", "dsr", "lyapunov",
              "spectral_radius", "grazing", "continues"):
        if f"attractor_{n}" in ds:
            frame[n] = ds[f"attractor_{n}"].values
    if "escapes" not in ds:
        return frame
    import pgtcore

    leaking = np.flatnonzero(ds.escapes.values > 0)
    if "fate_set_scan" in ds:  # one row per transient chaotic set past the horizon, its cells' share (label -4)
        transient = np.flatnonzero(ds.fate_set_attractor.values < 0)
        at = ds.fate_set_scan.values[transient]
        seen_only = np.setdiff1d(leaking, at)  # cells escaped, none stayed past its horizon
        k = np.concatenate([at, seen_only]).astype(int)
        saddles = pd.DataFrame({"scan_index": k, name: ds.scan.values[k], "kind": "transient chaotic set",
                                "label": TRANSIENT, "branch": -1, "response": -1,
                                "motion": int(pgtcore.Motion.CHAOTIC), "period": 0,
                                "fraction": np.concatenate([ds.fate_set_cells.values[transient], np.zeros(len(seen_only))])
                                / np.maximum(ds.n_computed.values[k], 1),
                                "escape_rate": ds.escape_rate.values[k], "escape_rate_err": ds.escape_rate_err.values[k],
                                "set": np.concatenate([transient, np.full(len(seen_only), -1)]),
                                "escapes": np.concatenate([ds.fate_set_escapes.values[transient],
                                                           np.zeros(len(seen_only), dtype=int)])})
        return pd.concat([frame, saddles], ignore_index=True).sort_values(["scan_index", "kind"], kind="stable") \
            .reset_index(drop=True)
    computed = np.maximum(ds.n_computed.values[leaking], 1)
    saddles = pd.DataFrame({"scan_index": leaking, name: ds.scan.values[leaking], "kind": "transient chaotic set",
                            "label": -3, "branch": -1, "response": -1, "motion": int(pgtcore.Motion.CHAOTIC),
                            "period": 0, "fraction": ds.n_transient.values[leaking] / computed,
                            "escape_rate": ds.escape_rate.values[leaking],
                            "escape_rate_err": ds.escape_rate_err.values[leaking]})
    return pd.concat([frame, saddles], ignore_index=True).sort_values(["scan_index", "kind"], kind="stable") \
        .reset_index(drop=True)


ESCAPE_COLUMNS = ("escape_rate", "escape_rate_err", "escape_rate_bound", "escapes", "escape_exposure",
                  "escape_at_risk", "n_transient")


def escape_rates(store: str | xr.Dataset) -> pd.DataFrame:
    """Per scan value, the escape rate of its cells from the chaotic set, as stored by the
    labelling (worker.run.postprocess.escape_tables): kappa per period with its standard error,
    or without an escape the 95 % bound; the mean lifetime 1 / kappa; the escapes and
    cell-periods it rests on; the cells left chaotic transients (reason transient)."""
    ds = open_study(store)
    if "escape_rate" not in ds:
        return pd.DataFrame()
    name = ds.attrs.get("spec", {}).get("scan", {}).get("name", "scan")
    frame = pd.DataFrame({name: ds.scan.values})
    for column in ESCAPE_COLUMNS:
        frame[column] = ds[column].values
    with np.errstate(divide="ignore"):
        frame["lifetime"] = np.where(frame.escape_rate > 0, 1.0 / frame.escape_rate, np.inf)
    return frame


def survival(store: str | xr.Dataset) -> xr.DataArray:
    """The stored Kaplan-Meier survival curves (scan value x time in periods): the share of
    a scan value's cells not yet captured by a periodic orbit (nor diverged)."""
    ds = open_study(store)
    if "survival" not in ds:
        raise NotComputed("the study is not labelled yet: its survival curves come with the labels")
    da = ds.survival.assign_coords(survival_time=ds.survival_time.values)
    da.attrs = {**da.attrs, "start": float(ds.attrs.get("spec", {}).get("integration", {}).get("probe_start", 256))}
    return views.named_array(da, views.axis_names(ds))


def lifetime_map(store: str | xr.Dataset, value: float) -> xr.DataArray:
    """How long each initial value wandered at the scan value nearest `value`: the capture
    time of periodic cells, the periods integrated for the others (attrs `captured_json`: per
    row, which cells were captured; the others never escaped within their time)."""
    import pgtcore

    ds = open_study(store)
    k = nearest_index(ds.scan.values, value, "value")
    cut = ds[["transient_periods", "motion"]].isel(scan=k).load()
    motion = cut.motion.values
    if not (motion >= 0).any():
        raise NotComputed(f"no cell at scan value {float(ds.scan.values[k]):g} is computed yet")
    times = cut.transient_periods.where(motion >= 0)
    captured = (motion == pgtcore.Motion.PERIODIC) | (motion == pgtcore.Motion.UNBOUNDED)
    times.attrs = {"long_name": "periods before capture (or integrated, if never captured)", "units": "period",
                   "captured_json": json.dumps(captured.tolist())}
    return views.named_array(times.rename("transient_periods"), views.axis_names(ds))


# -- take-away files ------------------------------------------------------------------------
NETCDF_ENGINE = "h5netcdf"  # netCDF-4: 64-bit integers, strings and compression (scipy's netCDF-3 has none)


def write_netcdf(obj: xr.Dataset | xr.DataArray, path: str) -> None:
    """A view (`dataset`, `basin`, `bifurcation`, ...) as a NetCDF-4 file, chunk by chunk
    for a lazy dataset (memory stays bounded whatever the study's size).

    The chunks are read in this process, whatever dask's default scheduler: in the service
    that is the study cluster's client, and shipping every chunk through the workers made a
    384-cell export take 6 s instead of 0.8 s (and took the workers from the studies)."""
    import dask

    ds = obj.to_dataset(promote_attrs=True) if isinstance(obj, xr.DataArray) else obj
    ds = ds.copy()
    encoding = {}
    for name, var in ds.variables.items():
        var.encoding = {}  # the store's zarr codecs and chunking mean nothing to NetCDF
        if var.ndim and var.dtype.kind in "fiub" and var.size > 1:
            encoding[name] = {"zlib": True, "complevel": 4}
    with dask.config.set(scheduler="synchronous"):
        ds.to_netcdf(path, engine=NETCDF_ENGINE, encoding=encoding)


def table_view(ds: xr.Dataset, table: str) -> xr.Dataset:
    """The catalogue (`attractor` dim), events (`event` dim) or escape rates (per scan value,
    with the survival curves) of a view as a Dataset."""
    if table == "escapes":
        return ds[[n for n in (*ESCAPE_COLUMNS, "survival") if n in ds]]
    dim = {"catalogue": "attractor", "events": "event"}[table]
    keep = [n for n, v in ds.data_vars.items() if v.dims[:1] == (dim,)]
    return ds[keep]  # with the coordinates of those variables' dims


def orbit_continuation(store: str) -> xr.Dataset:
    """The study's continued branches, bifurcations and two-parameter curves (the group
    `orbit_continuation`); bifurcation kinds as names, evidence per bifurcation (JSON).
    A continuation that found no branch is a result: every array with size 0 and attrs
    `status` (no-branch or failed), `reason`, `failures` and `tried` saying why; NotComputed
    only while the group is not written whole."""
    try:
        ds = xr.open_zarr(store, group="orbit_continuation", consolidated=False)
    except (KeyError, FileNotFoundError, OSError, ValueError):
        raise NotComputed("this study has no orbit continuation (yet)") from None
    if not ds.attrs.get("complete"):
        # a group left half-written by an interrupted or failed run (before this version, a
        # continuation with no branch): not a result to read
        raise NotComputed("this study's orbit continuation is not complete (not run yet, interrupted, or written "
                          "by a run that failed)")
    ds = ds.load()
    ds.attrs.setdefault("status", "ok" if ds.sizes.get("branch", 0) else "no-branch")
    ds.attrs.setdefault("reason", "")
    kinds = list(ds.attrs.get("kinds", []))
    codes = ds["bifurcation_kind"].values if "bifurcation_kind" in ds else np.zeros(0, np.int8)
    ds["bifurcation_type"] = ("bifurcation", np.array([kinds[k] for k in codes], dtype=object))
    curve_kinds = list(ds.attrs.get("curve_kinds", []))
    codes = ds["curve_kind"].values if "curve_kind" in ds else np.zeros(0, np.int8)
    ds["curve_type"] = ("curve", np.array([curve_kinds[k] for k in codes], dtype=object))
    return ds


# -- comparing studies ---------------------------------------------------------------------------
# Labels and branches are numbered within one study; what two studies share is the response
# (P1, P2, chaotic, unbounded, ...): comparisons are by response class.

CHANGE_FLAGS = {0: "same", 1: "changed", -1: "not compared"}  # -1: a cell not computed in one of the two


def _responses_at(ds: xr.Dataset, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The stored labels at scan index k and each cell's response name (P<n>, chaotic, ...;
    the reserved labels by name) from the catalogue of that scan value."""
    from pgtcore.vocabulary import LABEL_NAMES, attractor_name

    labels = ds.label.isel(scan=k).values
    names = {int(r["label"]): attractor_name(int(r["motion"]), int(r["period"]))
             for r in catalogue(ds, k).to_dict("records")}
    names.update(LABEL_NAMES)
    lookup = np.vectorize(lambda v: names.get(int(v), "unlabelled"), otypes=[object])
    return labels, lookup(labels) if labels.size else labels.astype(object)


def compare_fractions(stores: dict[str, str | xr.Dataset]) -> xr.Dataset:
    """Basin fractions of each response class (P1, P2, chaotic, unbounded, undetermined, not
    computed) along the scan of every study (`stores`: name -> store), on the union of their
    scan values (NaN where a study has no such value): `fraction` (study, response, scan)."""
    opened = {name: open_study(s) for name, s in stores.items()}
    scan = np.unique(np.concatenate([ds.scan.values for ds in opened.values()]))
    per: dict[str, dict[str, np.ndarray]] = {}
    for name, ds in opened.items():
        table: dict[str, np.ndarray] = {}
        cells = np.maximum(_study_of(ds).initial_values.counted(ds.label.values.reshape(ds.sizes["scan"], -1))[0], 1)
        for k in range(ds.sizes["scan"]):
            at = int(np.searchsorted(scan, ds.scan.values[k]))
            _, responses = _responses_at(ds, k)
            kinds, counts = np.unique(responses.ravel().astype(str), return_counts=True)
            for kind, count in zip(kinds, counts):
                table.setdefault(kind, np.where(np.isin(scan, ds.scan.values), 0.0, np.nan))[at] = count / cells[k]
        per[name] = table
    order = sorted({r for t in per.values() for r in t}, key=_response_order)
    values = np.full((len(per), len(order), len(scan)), np.nan)
    for i, name in enumerate(per):
        inside = np.isin(scan, opened[name].scan.values)
        for j, r in enumerate(order):
            values[i, j] = per[name].get(r, np.where(inside, 0.0, np.nan))
    scan_name = _scan_name(opened)
    return xr.Dataset({"fraction": (("study", "response", scan_name), values,
                                    {"long_name": "basin fraction of the response class"})},
                      coords={"study": list(per), "response": order,
                              scan_name: (scan_name, scan, {"long_name": scan_name})})


def _response_order(name: str) -> tuple:
    if name.startswith("P") and name[1:].isdigit():
        return (0, int(name[1:]), name)
    return (1, ["quasi-periodic", "chaotic", "undetermined", "unbounded", "not computed"].index(name)
            if name in ("quasi-periodic", "chaotic", "undetermined", "unbounded", "not computed") else 9, name)


def _scan_name(opened: dict[str, xr.Dataset]) -> str:
    names = {n: views.axis_names(ds).get("scan", "scan") for n, ds in opened.items()}
    if len(set(names.values())) > 1:
        raise OutOfGrid("studies", "the studies scan different parameters ("
                        + ", ".join(f"{n}: {v}" for n, v in names.items()) + "); a comparison needs one")
    return next(iter(names.values()))


def compare_bifurcation(stores: dict[str, str | xr.Dataset], coord: str = "x_s1") -> xr.Dataset:
    """Every catalogued attractor of every study at every scan value with its Poincare points
    of `coord`, one row a point (dim `point`): study, the scan value, the value, response,
    motion, period, basin fraction; what the compared bifurcation figure draws."""
    opened = {name: open_study(s) for name, s in stores.items()}
    scan_name = _scan_name(opened)
    cols: dict[str, list] = {k: [] for k in ("study", "scan", "value", "response", "motion", "period", "fraction")}
    from pgtcore.vocabulary import attractor_name

    for name, ds in opened.items():
        for a in attractor_diagram(ds, coord):
            p = np.asarray(a["points"], dtype=float)
            p = p[np.isfinite(p)]
            cols["study"] += [name] * len(p)
            cols["scan"] += [a["scan"]] * len(p)
            cols["value"] += p.tolist()
            cols["response"] += [attractor_name(a["motion"], a["period"])] * len(p)
            for k in ("motion", "period", "fraction"):
                cols[k] += [a[k]] * len(p)
    data = {k: ("point", np.asarray(v, dtype=object if k in ("study", "response") else None))
            for k, v in cols.items() if k != "scan"}
    data["fraction"] = ("point", np.asarray(cols["fraction"], dtype=float), {"long_name": "basin fraction of the "
                                                                                      "attractor"})
    data["value"] = ("point", np.asarray(cols["value"], dtype=float), {"long_name": f"{coord} at t = k T"})
    return xr.Dataset(data, coords={scan_name: ("point", np.asarray(cols["scan"], dtype=float))},
                      attrs={"coord": coord})


def same_grid(a: xr.Dataset, b: xr.Dataset) -> str | None:
    """Why two studies' basin maps are not on one grid (None: they are)."""
    na, nb = views.axis_names(a), views.axis_names(b)
    for axis in ("x", "y"):
        if na.get(axis) != nb.get(axis):
            return f"grid {axis}: {na.get(axis)} against {nb.get(axis)}"
        va, vb = a[axis].values, b[axis].values
        if va.shape != vb.shape or not np.allclose(va, vb, rtol=1e-9, atol=1e-12):
            return (f"grid {axis} ({na.get(axis)}): {len(va)} values in [{va.min():g}, {va.max():g}] against "
                    f"{len(vb)} in [{vb.min():g}, {vb.max():g}]")
    return None


def basin_difference(store_a: str | xr.Dataset, store_b: str | xr.Dataset, value: float,
                     names: tuple[str, str] = ("a", "b")) -> xr.Dataset:
    """Which cells of one grid reach a different response (attractor class and period) in
    study b than in study a at the scan value `value` (present in both): the stored labels
    and responses of each and `change` (0 same, 1 changed, -1 a cell not computed in one).
    Raises OutOfGrid at "studies" for different grids or scan parameters, at "value" for a
    value either study lacks; NotComputed where either has nothing at that value."""
    a, b = open_study(store_a), open_study(store_b)
    _scan_name({names[0]: a, names[1]: b})
    why = same_grid(a, b)
    if why is not None:
        raise OutOfGrid("studies", f"{names[0]} and {names[1]} are not on one grid ({why}); a basin difference "
                        "needs the same initial values")
    ka, kb = nearest_index(a.scan.values, value, "value"), nearest_index(b.scan.values, value, "value")
    sa, sb = float(a.scan.values[ka]), float(b.scan.values[kb])
    if not np.isclose(sa, sb, rtol=1e-9, atol=1e-12):
        raise OutOfGrid("value", f"{names[0]} has {sa:g} and {names[1]} {sb:g} nearest {value:g}; a basin difference "
                        "needs one scan value both studies computed")
    for ds, k, n in ((a, ka, names[0]), (b, kb, names[1])):
        if (ds.label.isel(scan=k).values == -1).all():
            raise NotComputed(f"{n}: no cell at scan value {sa:g} is labelled yet")
    la, ra = _responses_at(a, ka)
    lb, rb = _responses_at(b, kb)
    change = np.where((la == -1) | (lb == -1), -1, (ra != rb).astype(np.int8)).astype(np.int8)
    axes = views.axis_names(a)
    dims = (axes.get("x", "x"), axes.get("y", "y"))
    coords = {dims[0]: (dims[0], a.x.values, dict(a.x.attrs)), dims[1]: (dims[1], a.y.values, dict(a.y.attrs)),
              axes.get("scan", "scan"): sa}
    ds = xr.Dataset({f"label_{names[0]}": (dims, la, {"long_name": f"attractor label in {names[0]} (its own "
                                                                  "numbering)"}),
                     f"label_{names[1]}": (dims, lb, {"long_name": f"attractor label in {names[1]}"}),
                     f"response_{names[0]}": (dims, ra.astype(str), {"long_name": f"response in {names[0]}"}),
                     f"response_{names[1]}": (dims, rb.astype(str), {"long_name": f"response in {names[1]}"}),
                     "change": (dims, change, {"long_name": f"response in {names[1]} against {names[0]}",
                                               **views.flags(CHANGE_FLAGS)})},
                    coords=coords, attrs={"studies": f"{names[0]},{names[1]}",
                                          "changed_fraction": float((change == 1).mean())})
    for c in ds.coords.values():
        c.attrs = views.safe_attrs(c.attrs)
    return ds


# -- two-parameter maps --------------------------------------------------------------------------
# A study with a second scan axis (spec `scan2`) is stored along one flattened scan dimension
# (scan2-major) and viewed as a cube (scan2, scan, x, y): api.views.named. The map is read
# from that cube as stored; nothing is recomputed.

# The class of a cell's response drawn on a map: period n >= 1 as itself, the others by the
# reserved labels' codes (-1 not computed, -2 unbounded, -3 undetermined) and two of their own
RESPONSE_CODES = {-5: "chaotic", -4: "quasiperiodic", **views.RESERVED_LABELS}
MAP_VIEWS = ("response", "coexistence", "dsr")


class NotAMap(LookupError):
    """The study has one scan axis: it has no two-parameter map (the service answers 409)."""


def response_codes(motion: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Per cell: its period n (periodic), or -4 quasi-periodic, -5 chaotic, -2 unbounded,
    -3 undetermined, -1 not computed (RESPONSE_CODES)."""
    import pgtcore

    motion = np.asarray(motion)
    code = np.full(motion.shape, -1, dtype=np.int16)
    code[motion == pgtcore.Motion.UNDETERMINED] = -3
    code[motion == pgtcore.Motion.UNBOUNDED] = -2
    code[motion == pgtcore.Motion.QUASIPERIODIC] = -4
    code[motion == pgtcore.Motion.CHAOTIC] = -5
    periodic = motion == pgtcore.Motion.PERIODIC
    code[periodic] = np.asarray(period)[periodic]
    return code


def parameter_map(store: str | xr.Dataset, x: float | None = None, y: float | None = None) -> xr.Dataset:
    """The two-parameter map of a study with `scan2`, dims (scan2, scan, x, y) in the view's
    names (e.g. eps, omega, x_s1, v_s1), or without x/y where they are given (the nearest
    initial value): per cell `response` (RESPONSE_CODES, CF flags), `label`, `motion`,
    `period`, `dsr`; per parameter point `n_attractors` (distinct attractors the initial
    values reach: coexisting responses), `n_unbounded`, `n_undetermined` and `n_computed`
    (cells). Raises NotAMap for a one-axis study, NotComputed before any cell is done."""
    flat = open_study(store)
    layout = views.scan_axes(flat)
    if layout is None:
        raise NotAMap("this study has one scan axis: its spec has no scan2 (the map of a two-parameter study)")
    cube = views.named(flat)
    first, second = layout["axes"]
    names = views.axis_names(flat)
    xd, yd = names["x"], names["y"]
    cells = cube[["motion", "period", "label", "dsr"]]
    xv, yv = cube[xd].values, cube[yd].values
    if x is not None:
        cells = cells.isel({xd: [nearest_index(xv, x, "x")]})
    if y is not None:
        cells = cells.isel({yd: [nearest_index(yv, y, "y")]})
    cells = cells.load()
    if not (cells.motion.values >= 0).any():
        raise NotComputed("no cell of the map is computed yet")
    code = response_codes(cells.motion.values, cells.period.values)
    out = cells.assign(response=(cells.motion.dims, code, {
        "long_name": "response of the initial value: period n (n >= 1), or a reserved code",
        **views.flags({**RESPONSE_CODES, **{int(p): f"period-{int(p)}" for p in np.unique(code[code > 0])}})}))
    per_point = cube[[v for v in ("n_attractors", "n_unbounded", "n_undetermined", "n_computed") if v in cube]].load()
    out = out.assign({name: per_point[name] for name in per_point.data_vars})
    out["n_attractors"].attrs["long_name"] = "distinct attractors the initial values reach (coexisting responses)"
    out.attrs = {**{k: v for k, v in cube.attrs.items() if k in ("title", "Conventions", "source", "spec_json",
                                                                 "dimensions_json", "scan_axes_json", "pgt_view")},
                 "scan": first, "scan2": second}
    return out


def map_curves(store: str, scan: str, scan2: str, targets2: tuple[str, ...]) -> list[dict]:
    """The study's own two-parameter curves from its orbit continuation (fold, period
    doubling, ... in the plane of the first scan parameter and a second one) that lie in
    the map's plane: the second parameter is scan2 (or sets what scan2 sets). Empty where
    the study has none."""
    try:
        ds = orbit_continuation(store)
    except NotComputed:
        return []
    seconds = list(ds.attrs.get("curve_parameters", []))
    out = []
    for c in range(ds.sizes.get("curve", 0)):
        second = seconds[c].split("/") if c < len(seconds) else []
        if second != [scan2] and tuple(second) != tuple(targets2):
            continue
        on = ds["curve_point_curve"].values == c
        out.append({"type": str(ds["curve_type"].values[c]), scan: ds["curve_value"].values[on],
                    scan2: ds["curve_value2"].values[on]})
    return out
