"""PNG plots and trajectories rendered in a small pool of worker processes.

Rendering is CPU- and GIL-bound (~0.4 s a basin map) and a trajectory integrates the model:
in the API process either would stall every other request, status and health included.
Here they queue for a bounded number of processes; beyond `queue` waiting renders the
service answers 503 at once instead of letting requests pile up. Finished PNGs are cached
per study version, so a dashboard polling a done study renders each plot once.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import threading
from collections import OrderedDict
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from worker import queries
from worker.study import FieldError

from . import plots
from .encoding import encode


class Busy(Exception):
    """More renders are waiting than the pool accepts."""


class RenderFailed(Exception):
    """The render raised in its process (typically a store chunk that cannot be decoded)."""


def _names(spec: dict) -> tuple[str, str, str, dict]:
    """Scan name, grid axis names and the parameters the spec sets (for titles)."""
    scan = spec["scan"]["name"]
    others = dict(list((spec.get("params") or {}).items())[:5])
    if not spec.get("grid"):  # a sampled study: x is the sample index
        return scan, "sample", "", others
    return scan, spec["grid"]["x"]["coord"] + "1", spec["grid"]["y"]["coord"] + "1", others


def _heading(spec: dict, what: str, value: float | None = None) -> str:
    scan, _, _, others = _names(spec)
    what = f"{spec['name']}: {what}" if spec.get("name") else what
    return plots.title(what, scan, value, others)


def basin_plot(store: str, spec: dict, value: float, fmt: str, dpi: int) -> bytes:
    labels = queries.basin(store, value)
    scan, xn, yn, _ = _names(spec)
    xd, yd = labels.dims
    at = float(labels[scan])
    ds = queries.open_study(store)
    k = int(np.abs(ds.scan.values - at).argmin())
    points = queries.attractor_points(ds, k, xn, yn)
    return plots.basin(labels.values, labels[xd].values, labels[yd].values, queries.basin_catalogue(labels), points,
                       xn, yn, _heading(spec, "basins of attraction" + (" (running: partial)" if labels.attrs.get(
                           "partial") else ""), at), fmt, dpi)


def bifurcation_plot(store: str, spec: dict, coord: str, x: float | None, y: float | None, fmt: str, dpi: int) -> bytes:
    scan, _, _, _ = _names(spec)
    data = queries.coloured_bifurcation(store, coord)
    if x is not None or y is not None:  # one initial value: its points only
        ds = queries.open_study(store)
        pts = queries.bifurcation(ds, coord, x, y).load()
        flat = pts.values.reshape(pts.sizes[scan], -1)
        xs = np.repeat(pts[scan].values, flat.shape[1])
        ok = np.isfinite(flat.ravel())
        data = {"scan": xs[ok], "value": flat.ravel()[ok], "branch": np.full(ok.sum(), -4),
                "motion": np.repeat(ds.motion.sel(x=x if x is not None else ds.x.values[0], y=y if y is not None
                                                  else ds.y.values[0], method="nearest").values,
                                    flat.shape[1])[ok]}
    ds_scan = queries.open_study(store).scan.values
    return plots.bifurcation(ds_scan, data["scan"], data["value"], data["branch"], data["motion"], scan, coord,
                             _heading(spec, "bifurcation diagram (Poincare points)"), fmt, dpi)


def fractions_plot(store: str, spec: dict, fmt: str, dpi: int) -> bytes:
    f = queries.fractions(store)
    reserved = {r: v for r, v in f["reserved"].items() if v.any()}
    return plots.fractions(f["scan"], f["branches"], reserved, spec["scan"]["name"],
                           _heading(spec, "basin fractions along the scan"
                                    + (" (basin stability, sampled)" if spec.get("samples") else "")), fmt, dpi,
                           errors=f["branches_err"], reserved_errors=f["reserved_err"])


def samples_plot(store: str, spec: dict, value: float, coords: list[str], label: int | None, branch: int | None,
                 fmt: str, dpi: int) -> bytes:
    frame = queries.sampled_states(store, value, coords, label, branch)
    what = "initial values by the attractor they reach"
    if label is not None or branch is not None:
        what += f" ({'label ' + str(label) if label is not None else 'branch ' + str(branch)})"
    return plots.samples(frame[coords].to_numpy(), frame.branch.to_numpy(), coords[0], coords[1],
                         _heading(spec, what, frame.attrs["scan"]), fmt, dpi)


def rates_plot(store: str, spec: dict, fmt: str, dpi: int) -> bytes:
    r = queries.rate_curves(store)
    return plots.rates(r["scan"], r["branches"], r["mean"], spec["scan"]["name"],
                       _heading(spec, "dynamic stability (DSR), instability (DIR) and back-side (BDIR) rates"),
                       fmt, dpi)


def branches_plot(store: str, spec: dict, fmt: str, dpi: int) -> bytes:
    nodes = queries.branch_nodes(store)
    ev = queries.events(store).to_dict("records")
    scan = queries.open_study(store).scan.values
    return plots.branches(scan, nodes, ev, spec["scan"]["name"], _heading(spec, "branches and bifurcations"),
                          fmt, dpi)


def sections_plot(store: str, spec: dict, fmt: str, dpi: int) -> bytes:
    frame = queries.sections(store)
    scan = queries.open_study(store).scan.values
    crossings = {name: (frame.scan.values[frame.section == s], frame.v_s1.values[frame.section == s])
                 for name, s in (("Pi_s (x_s1 = D1)", 1), ("Pi_b (x_s1 = -D1)", -1))}
    return plots.sections(scan, crossings, spec["scan"]["name"], _heading(spec, "crossings of the sections"),
                          fmt, dpi)


def survival_plot(store: str, spec: dict, fmt: str, dpi: int) -> bytes:
    curves = queries.survival(store)
    rates = queries.escape_rates(store)
    scan = spec["scan"]["name"]
    return plots.survival(curves["survival_time"].values, curves.values, rates[scan].to_numpy(),
                          rates.escape_rate.to_numpy(), float(curves.attrs["start"]), scan,
                          _heading(spec, "survival of the chaotic transients and escape rates"), fmt, dpi)


def lifetime_plot(store: str, spec: dict, value: float, fmt: str, dpi: int) -> bytes:
    import json

    times = queries.lifetime_map(store, value)
    scan, xn, yn, _ = _names(spec)
    xd, yd = times.dims
    captured = np.array(json.loads(times.attrs["captured_json"]), dtype=bool)
    return plots.lifetime(times.values, captured, times[xd].values, times[yd].values, xn, yn,
                          _heading(spec, "transient lifetimes", float(times[scan])), fmt, dpi)


def evidence_line(tr: dict) -> str:
    """The stored class of a trajectory's cell with its evidence, one line."""
    if tr["motion"].startswith("period"):
        return (f"stored: {tr['motion']}, spectral radius {tr['spectral_radius']:.4g}, Newton residual "
                f"{tr['residual']:.1e}, captured after {tr['transient_periods']} periods")
    if tr["motion"] in ("chaotic", "quasiperiodic"):
        return (f"stored: {tr['motion']}, lambda T = {tr['lyapunov_T']:.3g} +- {tr['lyapunov_T_err']:.2g} over the "
                f"{tr['record_periods']} periods before period {tr['transient_periods']}")
    return f"stored: {tr['motion']} ({tr['reason']}) after {tr['transient_periods']} periods"


def trajectory(store: str, spec: dict, scan: float, x: float, y: float, periods: int, transient: bool,
               fmt: str | None, dpi: int = 150, max_points: int = queries.TRAJECTORY_POINTS) -> bytes:
    """The figure, or the JSON bytes (encoded here, in the render process: a long series is
    megabytes of text the API process's event loop must not spend its time on)."""
    tr = queries.cell_trajectory(store, scan, x, y, periods, transient=transient, max_points=max_points)
    if fmt:
        _, xn, yn, _ = _names(spec)
        what = f"cell {xn} = {tr['x']:g}, {yn} = {tr['y']:g}: {tr['motion']}"
        return plots.trajectory(tr["t"], tr["x_s1"], tr["v_s1"], tr["poincare"]["x_s1"], tr["poincare"]["v_s1"],
                                tr["backlash"], _heading(spec, what, tr["scan"]), fmt, dpi,
                                evidence=evidence_line(tr), transient=tr.get("transient"), capture=tr.get("capture"))
    return encode({k: v for k, v in tr.items() if k not in ("backlash", "scan_name")})


def _lower_priority() -> None:
    # on a small machine the renders compete with the API process for the cores: status
    # and health must win that competition
    try:
        os.nice(10)
    except OSError:
        pass


class Renderer:
    def __init__(self, processes: int, queue: int, cache_bytes: int = 64 * 2**20) -> None:
        # spawn: the API process has threads (Dask client, orchestrator); fork would copy their locks
        self._pool = ProcessPoolExecutor(processes, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_lower_priority)
        self._slots = threading.BoundedSemaphore(processes + queue)
        self._cache: OrderedDict[tuple, bytes] = OrderedDict()
        self._cache_bytes = cache_bytes
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def cached(self, key: tuple | None) -> bytes | None:
        """A finished figure, without touching the store (callers look here first)."""
        if key is None:
            return None
        with self._lock:
            data = self._cache.get(key)
            if data is not None:
                self._cache.move_to_end(key)
                self.hits += 1
            return data

    async def run(self, key: tuple | None, fn, *args) -> Any:
        hit = self.cached(key)
        if hit is not None:
            return hit
        if not self._slots.acquire(blocking=False):
            raise Busy()
        try:
            result = await asyncio.wrap_future(self._pool.submit(fn, *args))
        except (FieldError, queries.NotComputed):
            raise  # the request's (a value off the grid: 422) or the study's progress (409), not the store's fault
        except Exception as err:
            raise RenderFailed(f"{type(err).__name__}: {err}") from err
        finally:
            self._slots.release()
        if key is not None and isinstance(result, bytes):
            with self._lock:
                self.misses += 1
                self._cache[key] = result
                while sum(map(len, self._cache.values())) > self._cache_bytes and len(self._cache) > 1:
                    self._cache.popitem(last=False)
        return result

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
