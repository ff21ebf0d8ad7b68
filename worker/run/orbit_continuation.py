"""The orbit-continuation part of a study (spec `orbit_continuation:`): branches of periodic
orbits continued in the scan parameter over the scan's range, their located bifurcations,
the doubled branches switched onto at period doublings and two-parameter curves, stored in
the study's store as the group `orbit_continuation` (xarray.open_zarr(url,
group="orbit_continuation")). Written once, whole, after the grid; a recomputation replaces it."""

from __future__ import annotations

import json
import time
import traceback
import warnings
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
import zarr

import pgtcore
from pgtcore.continuation import (CURVE_KINDS, KINDS, Bifurcation, Branch, Curve, continue_curve, continue_orbit,
                                  switch_period_doubling, targets_of)
from pgtcore.errors import FieldError
from pgtcore.vocabulary import Motion

from ..store import StudyStore
from ..study import SpecError, Study

GROUP = "orbit_continuation"
LIVE_NAME = "continuation"  # its live progress object in the store (StoreProgress.write_live)


@dataclass
class Result:
    branches: list[Branch] = field(default_factory=list)
    parents: list[int] = field(default_factory=list)  # the bifurcation a branch was switched from, -1: a start
    starts: list[int] = field(default_factory=list)  # the spec's start index
    curves: list[Curve] = field(default_factory=list)
    failures: list[dict] = field(default_factory=list)  # starts or switches that found no orbit, and why
    tried: list[dict] = field(default_factory=list)  # every start and switch tried, with its outcome
    duplicates: list[dict] = field(default_factory=list)  # events located again on another branch: kept once

    @property
    def status(self) -> str:
        """ok: at least one branch; no-branch: every start failed (the reasons in failures)."""
        return "ok" if self.branches else "no-branch"

    def reason(self) -> str:
        """Why there is no branch, one line (empty when there is one)."""
        if self.branches:
            return ""
        if not self.failures:
            return "no start was continued"
        return "; ".join(f"start {f.get('start', '?')}"
                         + (f" ({f['direction']})" if "direction" in f else "") + f": {f['message']}"
                         for f in self.failures)


def validate(study: Study) -> None:
    """What only pgtcore knows: the second parameter of each curve (SpecError at its field)."""
    oc = study.spec.orbit_continuation
    if oc is None:
        return
    try:
        targets_of(study.spec.scan.targets)
    except FieldError as err:
        raise SpecError("scan.name", f"cannot be continued: {err.message}") from None
    max_period = study.spec.integration.max_period
    bound = pgtcore.Integration().bound
    for i, start in enumerate(oc.starts):
        where = f"orbit_continuation.starts[{i}]"
        if start.state is None and start.period > max_period:
            # a stored cell is periodic with a period the grid searched for: none can be this one
            raise SpecError(f"{where}.period", f"{start.period} is above integration.max_period = {max_period}, so no "
                            "stored cell can have it; give a state to start Newton from, or raise max_period")
        if start.state is not None:
            big = {k: v for k, v in start.state.items() if abs(v) >= bound}
            if big:
                raise SpecError(f"{where}.state", f"{', '.join(f'{k} = {v:g}' for k, v in big.items())}: beyond "
                                f"the divergence bound {bound:g}, where no orbit is continued")
    for i, curve in enumerate(oc.curves):
        try:
            targets = targets_of(curve.second)
        except FieldError as err:
            raise SpecError(f"orbit_continuation.curves[{i}].second", err.message) from None
        for v in (curve.start, curve.stop):
            try:
                study.base.replace(**{t: float(v) for t in targets})
            except pgtcore.ParameterError as err:
                raise SpecError(f"orbit_continuation.curves[{i}].start", err.message) from None


def _start_state(study: Study, store: StudyStore, index: int) -> tuple[pgtcore.Params, np.ndarray, str]:
    start = study.spec.orbit_continuation.starts[index]  # type: ignore[union-attr]
    p = study.continuation_base.replace(**{t: float(start.at) for t in study.spec.scan.targets})
    if start.state is not None:
        s = start.state
        x = pgtcore.initial_states(p, [s.get("x_s", 0.0)], [s.get("v_s", 0.0)], s.get("x_r", 0.0), s.get("v_r", 0.0))
        return p, x[0], "the given state"
    root = store.group("r")
    k = int(np.argmin(np.abs(study.scan_values - start.at)))
    period = root["period"][k].ravel()
    motion = root["motion"][k].ravel()
    hits = np.nonzero((period == start.period) & (motion == int(Motion.PERIODIC)))[0]
    if not len(hits):
        raise FieldError(f"orbit_continuation.starts[{index}]", f"no stored period-{start.period} cell at "
                         f"{study.spec.scan.name} = {study.scan_values[k]:g}; give a state")
    state = root["final_state"][k].reshape(-1, root["final_state"].shape[-1])[hits[0]]
    # the stored cell is at the stored scan value: the branch starts there
    return study.params_at(k), np.asarray(state, dtype=float), f"the stored period-{start.period} cell {int(hits[0])} " \
        f"at {study.spec.scan.name} = {study.scan_values[k]:g}"


class _StepReport:
    """What `compute` tells its on_step: each step as it begins (done, total), the running
    step's points as they come (done, total, step), and the end (total, total)."""

    def __init__(self, on_step: Callable[..., None] | None, parameter: str) -> None:
        self.on_step, self.parameter = on_step, parameter
        self.count = 0  # steps begun
        self.now = (0, 0)  # the running step's (done, total) as told when it began

    def begin(self, left: int) -> None:
        """A step begins: `left` known steps remain, this one included."""
        self.now = (self.count, self.count + max(left, 0))
        if self.on_step is not None:
            self.on_step(*self.now)
        self.count += 1

    def points(self, kind: str, max_points: int, start: float | None = None,
               bound: float | None = None) -> Callable[[int, float], None] | None:
        """The running step's on_point for pgtcore (None when nobody listens)."""
        on_step = self.on_step
        if on_step is None:
            return None

        def told(points: int, value: float) -> None:
            on_step(*self.now, {"kind": kind, "points": int(points), "max_points": int(max_points),
                                "parameter": self.parameter, "value": float(value), "start": start, "bound": bound})
        return told

    def end(self) -> None:
        if self.on_step is not None:
            self.on_step(self.count, self.count)


def compute(study: Study, store: StudyStore, on_step: Callable[..., None] | None = None) -> Result:
    """Every start both ways (or as asked), then the doubled branches breadth first (each
    distinct period doubling once: one located on two branches, or on a doubled branch
    that returns to it, is not switched at again), then the curves; what failed is kept in
    `failures` with what was tried, and a start that finds no orbit leaves the others.
    `on_step(done, total)` is told after every branch, switch and curve: `total` is what is
    known to be left so far (each curve spec counts one until the curves are chosen), so it
    grows as branches find period doublings (progress only). Within a step it is told again
    after every point the branch or curve accepts, with a third argument: the step's
    `kind` (branch, switch, curve), `points` so far of `max_points`, the `parameter` and its
    `value` now, and for a branch the `start` value and the `bound` it heads for."""
    oc = study.spec.orbit_continuation
    assert oc is not None
    settings = dict(study.spec.integration.kernel_settings())
    for name in ("method", "n_transient", "transient_budget", "n_record", "shoot_tol", "capture_radius", "max_period",
                 "chaos_tol", "probe_start", "verify_factor", "early_stop"):
        settings.pop(name, None)  # cell classification only; Integration's defaults stand
    steps = dict(ds=oc.ds, ds_max=oc.ds_max, max_points=oc.max_points, newton_tol=settings.pop("newton_tol", 1e-10))
    scan = study.scan_values
    bounds = (float(scan.min()), float(scan.max()))
    name = study.spec.scan.targets
    out = Result()
    queue: list[tuple[pgtcore.Params, np.ndarray, int, int, int, int, str]] = []
    for i, start in enumerate(oc.starts):
        try:
            p, x, origin = _start_state(study, store, i)
        except FieldError as err:
            out.failures.append({"start": i, "at": start.at, "period": start.period, "tried": "the stored cells",
                                 "field": err.field, "message": err.message})
            out.tried.append({"start": i, "outcome": "no start state"})
            continue
        for direction in ((1, -1) if start.direction == "both" else ((1,) if start.direction == "up" else (-1,))):
            queue.append((p, x, start.period, direction, i, -1, origin))
    bifs: list[tuple[int, Bifurcation]] = []
    report = _StepReport(on_step, study.spec.scan.name)
    for n, (p, x, period, direction, start_index, parent, origin) in enumerate(queue):
        report.begin(len(queue) - n + (len(bifs) if oc.switch else 0) + len(oc.curves))
        what = {"start": start_index, "at": float(getattr(p, name[0])), "period": period,
                "direction": "up" if direction > 0 else "down", "tried": f"Newton from {origin}"}
        if len(out.branches) >= oc.max_branches:
            out.tried.append({**what, "outcome": f"not run: max_branches = {oc.max_branches} reached"})
            continue
        try:
            towards = bounds[1] if direction > 0 else bounds[0]
            br = continue_orbit(p, x, period, name, bounds, direction=direction,
                                on_point=report.points("branch", oc.max_points, what["at"], towards), **steps, **settings)
        except FieldError as err:
            out.failures.append({**what, "field": err.field, "message": err.message})
            out.tried.append({**what, "outcome": "failed"})
            continue
        out.tried.append({**what, "outcome": f"branch {len(out.branches)}: {len(br)} points, stop {br.stop}"})
        _add(out, br, parent, start_index, bifs)
    # doubled branches (breadth first: each distinct located period doubling once)
    done = 0
    switched: list[Bifurcation] = []
    while oc.switch and done < len(bifs):
        report.begin(len(bifs) - done + len(oc.curves))
        b_index, bif = bifs[done]
        row = done
        done += 1
        if bif.kind != "period-doubling":
            continue
        what = {"bifurcation": row, "branch": b_index, "value": bif.value, "period": bif.period}
        seen = next((j for j, other in enumerate(switched) if other.same_as(bif)), None)
        if seen is not None:
            out.tried.append({**what, "outcome": "not switched again: the same period doubling as one tried before"})
            continue
        if bif.period * 2 > 64:
            out.tried.append({**what, "outcome": "not switched: the doubled period would exceed 64"})
            continue
        if len(out.branches) >= oc.max_branches:
            out.tried.append({**what, "outcome": f"not switched: max_branches = {oc.max_branches} reached"})
            continue
        switched.append(bif)
        p = study.continuation_base.replace(**{t: bif.value for t in name})
        try:
            br = switch_period_doubling(p, bif, name, bounds, on_point=report.points("switch", oc.max_points, bif.value),
                                        **steps, **settings)
        except FieldError as err:
            out.failures.append({**what, "field": err.field, "message": err.message})
            out.tried.append({**what, "outcome": "failed"})
            continue
        out.tried.append({**what, "outcome": f"branch {len(out.branches)}: {len(br)} points, stop {br.stop}"})
        _add(out, br, row, out.starts[b_index], bifs)
    chosen_all = [_distinct([b for _, b in bifs if b.kind == curve.kind])[: curve.max_curves] for curve in oc.curves]
    curves_left = sum(map(len, chosen_all))
    for i, (curve, chosen) in enumerate(zip(oc.curves, chosen_all)):
        for bif in chosen:
            report.begin(curves_left)
            curves_left -= 1
            p = study.continuation_base.replace(**{t: bif.value for t in name})
            try:
                out.curves.append(continue_curve(p, bif, name, curve.second, bounds, (curve.start, curve.stop),
                                                 max_points=curve.max_points, ds=oc.ds, ds_max=oc.ds_max,
                                                 on_point=report.points("curve", 2 * curve.max_points, bif.value),
                                                 **settings))
            except FieldError as err:
                out.failures.append({"curve": i, "value": bif.value, "field": err.field, "message": err.message})
    report.end()
    return out


def _distinct(bifs: list[Bifurcation]) -> list[Bifurcation]:
    kept: list[Bifurcation] = []
    for b in bifs:
        if not any(b.same_as(k) for k in kept):
            kept.append(b)
    return kept


def _add(out: Result, br: Branch, parent: int, start: int, bifs: list[tuple[int, Bifurcation]]) -> None:
    """A branch and its events; an event already located on an earlier branch (the down branch
    back through the up branch's region after a fold, a doubled branch ending on another
    period doubling) is not listed again, but noted in `duplicates`."""
    index = len(out.branches)
    kept = []
    for b in br.bifurcations:
        first = next((j for j, (_, other) in enumerate(bifs) if other.same_as(b)), None)
        if first is None:
            kept.append(b)
        else:
            out.duplicates.append({"bifurcation": first, "branch": index, "kind": b.kind, "value": b.value})
    if len(kept) != len(br.bifurcations):
        br = replace(br, bifurcations=tuple(kept))
    out.branches.append(br)
    out.parents.append(parent)
    out.starts.append(start)
    bifs.extend((index, b) for b in br.bifurcations)


def write(store: StudyStore, result: Result, n_state: int, status: str = "", reason: str = "") -> None:
    """The group `orbit_continuation`: points of all branches along `point` (with their
    branch), bifurcations along `bifurcation`, two-parameter curve points along `curve_point`;
    every array there (size 0 where nothing was found), and attrs `status` (ok | no-branch |
    failed), `reason`, `failures` and `tried` (JSON) saying what was tried and why it found
    nothing. `n_state` is the state's width (4N), so that an empty result has its shapes."""
    root = store.group("r+")
    group = root.require_group(GROUP)
    brs = result.branches
    nd = brs[0].states.shape[1] if brs else n_state
    nm = max((b.multipliers.shape[1] for b in brs), default=0)
    cat = (lambda f, empty: np.concatenate([f(b) for b in brs]) if brs else empty)  # noqa: E731
    mult = cat(lambda b: b.multipliers, np.zeros((0, nm), complex))
    bif_rows = [(i, b) for i, br in enumerate(brs) for b in br.bifurcations]
    bif_mult = np.array([b.multipliers for _, b in bif_rows]) if bif_rows else np.zeros((0, nm), complex)
    curves = result.curves
    pmax = max((b.period for b in brs), default=1)
    arrays = {
        "point_branch": (np.concatenate([np.full(len(b), i) for i, b in enumerate(brs)]).astype(np.int32)
                         if brs else np.zeros(0, np.int32), ("point",)),
        "value": (cat(lambda b: b.values, np.zeros(0)), ("point",)),
        "orbit_state": (cat(lambda b: b.states, np.zeros((0, nd))), ("point", "state")),
        "multiplier_re": (mult.real.copy(), ("point", "multiplier")),
        "multiplier_im": (mult.imag.copy(), ("point", "multiplier")),
        "spectral_radius": (cat(lambda b: b.spectral_radius, np.zeros(0)), ("point",)),
        "stable": (cat(lambda b: b.stable, np.zeros(0, bool)), ("point",)),
        "residual": (cat(lambda b: b.residual, np.zeros(0)), ("point",)),
        "arclength": (cat(lambda b: b.arclength, np.zeros(0)), ("point",)),
        "cycle_x_s1": (np.concatenate([np.pad(b.cycles[:, :, 0], ((0, 0), (0, pmax - b.period)),
                                              constant_values=np.nan) for b in brs]) if brs else np.zeros((0, 1)),
                       ("point", "cycle")),
        "x_s1_min": (cat(lambda b: b.x_min[:, 0], np.zeros(0)), ("point",)),
        "x_s1_max": (cat(lambda b: b.x_max[:, 0], np.zeros(0)), ("point",)),
        "branch_period": (np.array([b.period for b in brs], dtype=np.int32), ("branch",)),
        "branch_parent": (np.array(result.parents, dtype=np.int32), ("branch",)),
        "branch_start": (np.array(result.starts, dtype=np.int32), ("branch",)),
        "bifurcation_branch": (np.array([i for i, _ in bif_rows], dtype=np.int32), ("bifurcation",)),
        "bifurcation_kind": (np.array([KINDS.index(b.kind) for _, b in bif_rows], dtype=np.int8), ("bifurcation",)),
        "bifurcation_value": (np.array([b.value for _, b in bif_rows], dtype=float), ("bifurcation",)),
        "bifurcation_state": (np.array([b.state for _, b in bif_rows]).reshape(-1, nd), ("bifurcation", "state")),
        "bifurcation_tolerance": (np.array([b.tolerance for _, b in bif_rows], dtype=float), ("bifurcation",)),
        "bifurcation_multiplier_re": (bif_mult.real.copy(), ("bifurcation", "multiplier")),
        "bifurcation_multiplier_im": (bif_mult.imag.copy(), ("bifurcation", "multiplier")),
        "curve_point_curve": (np.concatenate([np.full(len(c), i) for i, c in enumerate(curves)]).astype(np.int32)
                              if curves else np.zeros(0, np.int32), ("curve_point",)),
        "curve_value": (np.concatenate([c.values[:, 0] for c in curves]) if curves else np.zeros(0), ("curve_point",)),
        "curve_value2": (np.concatenate([c.values[:, 1] for c in curves]) if curves else np.zeros(0),
                         ("curve_point",)),
        "curve_kind": (np.array([CURVE_KINDS.index(c.kind) for c in curves], dtype=np.int8), ("curve",)),
    }
    for key, (values, dims) in arrays.items():
        shape = values.shape
        arr = group.create_array(key, shape=shape, chunks=tuple(max(1, n) for n in shape), dtype=values.dtype,
                                 dimension_names=dims, overwrite=True)
        if values.size:
            arr[...] = values
    group.attrs.update({
        "parameter": list(brs[0].parameter) if brs else [],
        "kinds": list(KINDS), "curve_kinds": list(CURVE_KINDS),
        "curve_parameters": ["/".join(c.parameters[1]) for c in curves],
        "branch_stop": [b.stop for b in brs],
        "bifurcation_evidence": json.dumps([_jsonable(b.evidence) for _, b in bif_rows]),
        "curve_stop": [",".join(c.stop) for c in curves],
        "failures": json.dumps(_jsonable_all(result.failures)),
        "tried": json.dumps(_jsonable_all(result.tried)),
        "duplicates": json.dumps(_jsonable_all(result.duplicates)),
        "status": status or result.status,
        "reason": reason if status else result.reason(),
        "complete": 1,
    })
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=UserWarning)
        zarr.consolidate_metadata(store._mapper())


def _jsonable(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, (np.floating, np.integer, np.bool_)):
            v = v.item()
        out[k] = v
    return out


def _jsonable_all(rows: list[dict]) -> list[dict]:
    return [_jsonable(r) for r in rows]


def run(store_url: str, storage_options: dict | None = None) -> dict:
    """Compute and store the study's orbit continuation (a Dask task); a summary back. Its
    steps are told in the store's live area (LIVE_NAME, StoreProgress.write_live) as they
    begin: best effort, progress only."""
    store = StudyStore(store_url, storage_options)
    study = store.study()
    n_state = 4 * study.base.n_planets

    def told(done: int, total: int, step: dict | None = None) -> None:
        try:
            store.write_live(LIVE_NAME, {"done": done, "total": total, "step": step, "at": time.time()})
        except Exception:  # noqa: BLE001 -- progress only
            pass

    try:
        result = compute(study, store, told)
        status, reason = result.status, result.reason()
    except Exception as err:  # noqa: BLE001 - a post-processing step never fails the computed grid
        result = Result(failures=[{"stage": "orbit continuation", "message": f"{type(err).__name__}: {err}",
                                   "traceback": traceback.format_exc(limit=8)}])
        status, reason = "failed", f"the continuation failed: {type(err).__name__}: {err}"
    write(store, result, n_state, status, reason)
    return {"status": status, "reason": reason, "branches": len(result.branches),
            "points": int(sum(len(b) for b in result.branches)),
            "bifurcations": int(sum(len(b.bifurcations) for b in result.branches)), "curves": len(result.curves),
            "failures": len(result.failures)}


def done(store: StudyStore) -> bool:
    try:
        return bool(store.group("r")[GROUP].attrs.get("complete", False))
    except KeyError:
        return False
