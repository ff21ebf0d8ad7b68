"""PNG plots and trajectories rendered in a small pool of worker processes.

Rendering is CPU- and GIL-bound (~0.4 s a basin map) and a trajectory integrates the model:
in the API process either would stall every other request, status and health included.
Here they queue for a bounded number of processes; beyond `queue` waiting renders the
service answers 503 at once instead of letting requests pile up. Finished PNGs are cached
per study version, so a dashboard polling a done study renders each plot once.
"""

from __future__ import annotations

import json
import asyncio
import multiprocessing
import os
import threading
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from api.spec import StudySpec, has_map
from worker import queries
from worker.run import lifeline
from worker.study import FieldError, Study, units

import figures as plots
from .cache import Bounded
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
    return plots.title(what, scan, value, others)


# a spec (its JSON text) -> the StudySpec it validates to, once a process (service.cache: 64
# specs): a figure's axes and panels ask for it several times, and a render process draws
# the same few studies over and over
_SPECS: Bounded[StudySpec] = Bounded(max_entries=64)


def typed_spec(spec: dict) -> StudySpec:
    key = json.dumps(spec, sort_keys=True)
    found = _SPECS.get(key)
    if found is None:
        found = StudySpec.model_validate(spec)
        _SPECS.put(key, found)
    return found


# a spec (its JSON text) -> its Study, once a process (service.cache: 64 studies), as _SPECS
_STUDIES: Bounded[Study] = Bounded(max_entries=64)


def study_of(spec: dict) -> Study:
    key = json.dumps(spec, sort_keys=True)
    found = _STUDIES.get(key)
    if found is None:
        found = Study.from_spec(typed_spec(spec))
        _STUDIES.put(key, found)
    return found


def axis(spec: dict, quantity: str, out: plots.Output, omega: float | None = None) -> plots.Axis:
    """The figure axis of a quantity: symbol and unit (physical where the spec says how and
    the request did not ask for dimensionless units), and the factor to it."""
    label, factor = units.axis(typed_spec(spec), quantity, physical=out.physical, omega=omega)
    return plots.Axis(label, factor)


def on_slice(store: str, spec: dict, value2: float, fn: Any, *args: Any) -> bytes:
    """`fn` drawn from a map's slice of fixed scan2 = `value2` (queries.map_slice) as from a
    one-axis study: the real first axis, the slice's scan2 value among the title's parameters."""
    return fn(queries.map_slice(store, value2), queries.slice_spec(spec, value2), *args)


def basin_plot(store: str, spec: dict, value: float, out: plots.Output, index: int | None = None) -> bytes:
    """`index`: the scan index of `value`, where the caller resolved it (the service's
    request did); the store is opened once."""
    ds = queries.open_study(store)
    labels = queries.basin(ds, value, index)
    scan, xn, yn, _ = _names(spec)
    xd, yd = labels.dims
    at = float(labels[scan])
    k = int(np.abs(ds.scan.values - at).argmin()) if index is None else index
    points = queries.attractor_points(ds, k, xn, yn)
    return plots.basin(labels.values, labels[xd].values, labels[yd].values, queries.basin_catalogue(labels), points,
                       axis(spec, xn, out), axis(spec, yn, out),
                       _heading(spec, "basins of attraction" + (" (running: partial)" if labels.attrs.get(
                           "partial") else ""), at), out, fates=json.loads(labels.attrs.get("fates_json", "[]")))


MAX_MAP_PANELS = 12  # initial values drawn side by side on one map figure (more: pick one with x and y)


def map_panels(m, view: str) -> list[plots.MapPanel]:
    """The panels of a map view from `queries.parameter_map`: one per initial value (response,
    dsr), or one of coexisting responses per parameter point (coexistence: the distinct
    attractors, and unbounded as one more response where an initial value diverges)."""
    if view == "coexistence":
        count = m["n_attractors"].values + (m["n_unbounded"].values > 0)
        return [plots.MapPanel(np.where(m["n_computed"].values > 0, count, np.nan).astype(float), "")]
    variable = m["response" if view == "response" else "dsr"]
    xd, yd = variable.dims[2:]
    out = []
    for i, xv in enumerate(m[xd].values):
        for j, yv in enumerate(m[yd].values):
            out.append(plots.MapPanel(variable.values[:, :, i, j], f"{xd} = {xv:g}, {yd} = {yv:g}"))
    return out


def map_plot(store: str, spec: dict, view: str, x: float | None, y: float | None, out: plots.Output) -> bytes:
    m = queries.parameter_map(store, x, y)
    first, second = m.attrs["scan"], m.attrs["scan2"]
    panels = map_panels(m, view)
    targets2 = tuple(typed_spec(spec).scan2.targets)  # type: ignore[union-attr]  # a map has scan2
    curves = queries.map_curves(store, first, second, targets2) if spec.get("orbit_continuation") else []
    what = {"response": "response of each initial value", "coexistence": "coexisting responses",
            "dsr": "dynamic stability rate (DSR) of each initial value"}[view]
    return plots.parameter_map(view, m[first].values, m[second].values, panels, axis(spec, first, out),
                               axis(spec, second, out), _heading(spec, f"{what}: {first} x {second}"), out=out,
                               curves=curves, curve_keys=(first, second))


def bifurcation_plot(store: str, spec: dict, coord: str, x: float | None, y: float | None, out: plots.Output) -> bytes:
    scan, _, _, _ = _names(spec)
    ds = queries.open_study(store)
    cells = None
    attractors: list = []
    if x is not None or y is not None:  # one initial value: its points only
        pts = queries.bifurcation(ds, coord, x, y).load()
        flat = pts.values.reshape(pts.sizes[scan], -1)
        xs = np.repeat(pts[scan].values, flat.shape[1])
        ok = np.isfinite(flat.ravel())
        motion = ds.motion.sel(x=x if x is not None else ds.x.values[0], y=y if y is not None else ds.y.values[0],
                               method="nearest").values
        cells = {"scan": xs[ok], "value": flat.ravel()[ok], "motion": np.repeat(motion, flat.shape[1])[ok]}
    else:
        attractors = queries.attractor_diagram(ds, coord)
    what = "bifurcation diagram (Poincare points" + (", every attractor once)" if cells is None else
                                                    f" of one initial value: {x}, {y})")
    return plots.bifurcation(ds.scan.values, attractors, axis(spec, scan, out), axis(spec, coord, out),
                             _heading(spec, what), out, cells=cells)


def fractions_plot(store: str, spec: dict, out: plots.Output) -> bytes:
    """Basin fractions as t -> infinity where the study has them (the cells past their
    predictability horizon counted through their sets' exit distributions), else the
    stored labels' fractions."""
    f = queries.fractions(store)
    asymptotic = "branches_asymptotic" in f
    if asymptotic:
        f = {**f, "branches": f["branches_asymptotic"], "branches_err": f["branches_asymptotic_err"],
             "reserved": f["reserved_asymptotic"], "reserved_err": f["reserved_asymptotic_err"]}
    reserved = {r: v for r, v in f["reserved"].items() if np.nan_to_num(v).any()}
    names = {int(n["branch"]): plots.response_name(n) for n in sorted(queries.branch_nodes(store),
                                                                       key=lambda n: -n["scan"]) if n["branch"] >= 0}
    return plots.fractions(f["scan"], f["branches"], reserved, axis(spec, spec["scan"]["name"], out),
                           _heading(spec, "basin fractions along the scan"
                                    + (" as t -> infinity" if asymptotic else "")
                                    + ("" if has_map(spec) else " (basin stability, sampled)")), out,
                           errors=f["branches_err"], reserved_errors=f["reserved_err"], names=names)


def samples_plot(store: str, spec: dict, value: float, coords: list[str], label: int | None, branch: int | None,
                 out: plots.Output) -> bytes:
    frame = queries.sampled_states(store, value, coords, label, branch)
    what = "initial values by the attractor they reach"
    if label is not None or branch is not None:
        what += f" ({'label ' + str(label) if label is not None else 'branch ' + str(branch)})"
    return plots.samples(frame[coords].to_numpy(), frame.branch.to_numpy(), axis(spec, coords[0], out),
                         axis(spec, coords[1], out), _heading(spec, what, frame.attrs["scan"]), out)


def rates_plot(store: str, spec: dict, out: plots.Output) -> bytes:
    r = queries.rate_curves(store)
    return plots.rates(r["scan"], r["branches"], r["mean"], axis(spec, spec["scan"]["name"], out),
                       _heading(spec, "dynamic stability (DSR), instability (DIR) and back-side (BDIR) rates"), out)


def branches_plot(store: str, spec: dict, out: plots.Output) -> bytes:
    nodes = queries.branch_nodes(store)
    ev = queries.events(store).to_dict("records")
    scan = queries.open_study(store).scan.values
    return plots.branches(scan, nodes, ev, axis(spec, spec["scan"]["name"], out),
                          _heading(spec, "branches and bifurcations"), out)


def sections_plot(store: str, spec: dict, out: plots.Output) -> bytes:
    frame = queries.sections(store)
    scan = queries.open_study(store).scan.values
    crossings = {name: (frame.scan.values[frame.section == s], frame.v_s1.values[frame.section == s])
                 for name, s in (("Pi_s (x_s1 = D1)", 1), ("Pi_b (x_s1 = -D1)", -1))}
    v = axis(spec, "v_s1", out)
    return plots.sections(scan, crossings, axis(spec, spec["scan"]["name"], out),
                          _heading(spec, "crossings of the sections"), out,
                          v_axis=plots.Axis(v.label + " at the crossing", v.factor))


def survival_plot(store: str, spec: dict, out: plots.Output) -> bytes:
    curves = queries.survival(store)
    rates = queries.escape_rates(store)
    scan = spec["scan"]["name"]
    return plots.survival(curves["survival_time"].values, curves.values, rates[scan].to_numpy(),
                          rates.escape_rate.to_numpy(), float(curves.attrs["start"]), axis(spec, scan, out),
                          _heading(spec, "survival of the chaotic transients and escape rates"), out,
                          kappa_err=rates.escape_rate_err.to_numpy() if "escape_rate_err" in rates else None)


def lifetime_plot(store: str, spec: dict, value: float, out: plots.Output) -> bytes:
    import json

    times = queries.lifetime_map(store, value)
    scan, xn, yn, _ = _names(spec)
    xd, yd = times.dims
    captured = np.array(json.loads(times.attrs["captured_json"]), dtype=bool)
    return plots.lifetime(times.values, captured, times[xd].values, times[yd].values, axis(spec, xn, out),
                          axis(spec, yn, out), _heading(spec, "transient lifetimes", float(times[scan])), out)


def evidence_line(tr: dict, replay: bool = False) -> str:
    """The stored class of a trajectory's cell with its evidence, one line; `replay`: with how
    far the replayed transient of a periodic cell ends from its orbit (the page's line)."""
    if tr["motion"] == plots.attractor_name(plots.Motion.PERIODIC, tr["period"]):
        ends = tr.get("replay_distance")
        replayed = f" (replay ends {ends:.2g} from the orbit)" if replay and ends is not None else ""
        return (f"stored: {tr['motion']}, spectral radius {tr['spectral_radius']:.4g}, Newton residual "
                f"{tr['residual']:.1e}, captured after {tr['transient_periods']} periods{replayed}")
    if tr["motion"] in (plots.MOTION_NAMES[plots.Motion.CHAOTIC], plots.MOTION_NAMES[plots.Motion.QUASIPERIODIC]):
        return (f"stored: {tr['motion']}, lambda T = {tr['lyapunov_T']:.3g} +- {tr['lyapunov_T_err']:.2g} over the "
                f"{tr['record_periods']} periods before period {tr['transient_periods']}")
    return f"stored: {tr['motion']} ({tr['reason']}) after {tr['transient_periods']} periods"


def trajectory(store: str, spec: dict, scan: float, x: float, y: float, periods: int, transient: bool,
               out: plots.Output | None, coord: str = "x_s1", max_points: int = queries.TRAJECTORY_POINTS,
               index: int | None = None) -> bytes:
    """The figure, or the JSON bytes (encoded here, in the render process: a long series is
    megabytes of text the API process's event loop must not spend its time on). `index`: the
    scan index of `scan` the request resolved; the cell's Study is the one of `spec` (the
    store's own: the registry's spec, or a map slice's), built once a process."""
    tr = queries.cell_trajectory(store, scan, x, y, periods, transient=transient, spectrum_of=coord,
                                 max_points=max_points, index=index, study=study_of(spec))
    if out is not None:
        scan_name, xn, yn, _ = _names(spec)
        what = f"cell {xn} = {tr['x']:g}, {yn} = {tr['y']:g}: {tr['motion']}"
        omega = tr["omega"]
        series = {"t": tr["t"], "x_s1": tr["states"]["x_s1"], "v_s1": tr["states"]["v_s1"],
                  "px": tr["poincare"]["x_s1"], "pv": tr["poincare"]["v_s1"], "T": 2.0 * np.pi / omega}
        return plots.trajectory(series, tr["backlash"], _heading(spec, what, tr["scan"]), out,
                                evidence=evidence_line(tr), transient=tr.get("transient"), capture=tr.get("capture"),
                                spectrum=tr.get("spectrum"),
                                axes_of={q: axis(spec, q, out, omega=omega) for q in ("x_s1", "v_s1", "t", "f")})
    # the page shows the line as it is: the class's name and its evidence, in the vocabulary's words
    return encode({**{k: v for k, v in tr.items() if k not in ("backlash", "scan_name")},
                   "evidence": evidence_line(tr, replay=True)})


def _ready() -> bool:
    return True


def _lower_priority() -> None:
    # on a small machine the renders compete with the API process for the cores: status
    # and health must win that competition
    try:
        os.nice(10)
    except OSError:
        pass


def _init_render_process(parent: int) -> None:
    """Each render process: a lower priority, and an end with the service however it dies (a
    SIGKILLed service left one render process and the resource tracker running per crash)."""
    _lower_priority()
    lifeline.watch_parent(parent)


class Renderer:
    def __init__(self, processes: int, queue: int, cache_bytes: int = 64 * 2**20) -> None:
        self._processes = processes
        self._pool = self._new_pool()
        self._closed = False
        self._slots = threading.BoundedSemaphore(processes + queue)
        # drawn figures by (study id, study version, the figure's request): `cache_bytes` of them
        self._cache: Bounded[bytes] = Bounded(max_bytes=cache_bytes)

    def _new_pool(self) -> ProcessPoolExecutor:
        # spawn: the API process has threads (Dask client, orchestrator); fork would copy their locks
        return ProcessPoolExecutor(self._processes, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_init_render_process, initargs=(os.getpid(),))

    def cached(self, key: tuple | None) -> bytes | None:
        """A finished figure, without touching the store (callers look here first)."""
        return None if key is None else self._cache.get(key)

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
            self._cache.put(key, result)
        return result

    def warm(self) -> None:
        """Start the render processes now (a no-op task): the first figure does not wait for
        a spawn, and the processes exist from the start (and end with `close`). After a
        `close` (one app serves several lifespans, e.g. ASGI test clients) a new pool starts."""
        if self._closed:
            self._pool, self._closed = self._new_pool(), False
        self._pool.submit(_ready)

    def pids(self) -> list[int]:
        """The render processes now alive (for tests and operators: they end with the service)."""
        return [p.pid for p in list(getattr(self._pool, "_processes", {}).values()) if p.is_alive()]

    def close(self, timeout: float = 5.0) -> None:
        """End the render processes: queued renders cancelled, a running one given `timeout`
        seconds, then killed; and multiprocessing's resource tracker, which the spawned pool
        started and which would outlive the service (it was left running after SIGTERM)."""
        processes = list(getattr(self._pool, "_processes", {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._closed = True
        for p in processes:
            p.join(timeout)
            if p.is_alive():
                p.kill()
                p.join(1.0)
        from multiprocessing import resource_tracker

        tracker = getattr(resource_tracker, "_resource_tracker", None)
        if tracker is not None and getattr(tracker, "_pid", None) is not None:
            tracker._stop()  # private in 3.11-3.13 (no public way to stop it)


def _continuation_arrays(store: str) -> dict:
    ds = queries.orbit_continuation(store)
    out = {name: ds[name].values for name in ds.data_vars}
    out["curve_parameters"] = list(ds.attrs.get("curve_parameters", []))
    return out


def continuation_plot(store: str, spec: dict, view: str, out: plots.Output, y_range: str = "branches") -> bytes:
    scan, _, _, _ = _names(spec)
    oc = _continuation_arrays(store)
    if view == "curves":
        return plots.continued_curves(oc, axis(spec, scan, out), _heading(spec, "two-parameter curves"), out)
    grid: Any = store
    what = "continued branches on the bifurcation diagram"
    if spec.get("scan2"):  # a map: the branches were continued at scan2's first value, on that slice's grid
        at = float(typed_spec(spec).scan2.array()[0])  # type: ignore[union-attr]
        grid = queries.map_slice(store, at)
        what += f" at {spec['scan2']['name']} = {at:g}"
    data = queries.coloured_bifurcation(grid, "x_s1")
    x = axis(spec, "x_s1", out)
    return plots.continued_branches(data["scan"], data["value"], oc, axis(spec, scan, out),
                                    _heading(spec, what), out, y_range,
                                    coord_axis=plots.Axis(x.label + " at t = kT", x.factor))


def compare_plot(stores: dict[str, str], specs: dict[str, dict], what: str, value: float | None, coord: str,
                 out: plots.Output, labels: dict[str, str] | None = None,
                 slices: dict[str, float] | None = None) -> bytes:
    """The figure of GET /compare: the studies' fractions or bifurcation diagrams overlaid,
    or the difference of two basin maps (what: fractions | bifurcation | basin); `labels`:
    study id -> its name in the legend (default: the spec's name, else the id's first 8);
    `slices`: a map's study id -> the scan2 value of its slice compared (the title names it)."""
    first = next(iter(specs.values()))
    scan = first["scan"]["name"]
    label = labels or {sid: specs[sid].get("name") or sid[:8] for sid in stores}
    slices = slices or {}
    names = ", ".join(label[sid] + (f" ({specs[sid]['scan2']['name']} = {slices[sid]:g})" if sid in slices else "")
                      for sid in stores)
    sources = queries.on_slices(stores, slices)
    if what == "fractions":
        f = queries.compare_fractions(sources)
        return plots.compared_fractions(f[scan].values, f.fraction.values, [label[str(s)] for s in f.study.values],
                                        list(f.response.values), axis(first, scan, out),
                                        f"basin fractions by response: {names}", out)
    if what == "bifurcation":
        b = queries.compare_bifurcation(sources, coord)
        study = b.study.values.astype(str)
        points = {label[n]: {"scan": b[scan].values[study == n], "value": b.value.values[study == n],
                      "periodic": b.motion.values[study == n] == int(plots.Motion.PERIODIC)} for n in stores}
        return plots.compared_bifurcation(points, b[scan].values, axis(first, scan, out), axis(first, coord, out),
                                          f"bifurcation diagrams (every attractor once): {names}", out)
    a, b_ = list(stores)
    d = queries.basin_difference(sources[a], sources[b_], value, names=(a, b_))
    _, xn, yn, _ = _names(first)
    return plots.basin_difference(d.change.values, d[f"response_{a}"].values, d[f"response_{b_}"].values,
                                  d[xn].values, d[yn].values, (label[a], label[b_]), axis(first, xn, out),
                                  axis(first, yn, out), f"where the response differs: {label[b_]} against {label[a]} at {scan} = {float(d[scan]):g}"
                                  + (f" ({names})" if slices else ""), out)
