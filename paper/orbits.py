"""Orbits the paper claims and the grid studies do not find, and Fig. 10's points A-D by
continuation (pgtcore.continuation), written as a section of docs/reproduction.md.

For each periodic response a claim names (`Claim.orbits`) that the study's attractors at that
value do not contain: Newton on P^p (pgtcore.shoot) from seeds taken where an orbit of period
p is most likely, the closest p-returns |P^p(x) - x| among the study's own cells' final states
and the points of a record iterated from them (unstable periodic orbits are dense in a
chaotic set: its near-returns lie next to them); each converged orbit is kept if its least
period is p and it is not one found before (a shift of its cycle). The least unstable orbit
found is reported with its Floquet multipliers, and where the study stores a stable orbit of
that period at another scan value, that orbit is continued in the scan parameter to the
paper's value too.

Fig. 10's A-D under each model variant: the period-1 orbit at omega 2.7, eps 0.0025 is
continued up in eps; A is its first grazing of +D (a mesh's separation starts), B its first
period doubling, C the first grazing on the doubled branch, and the first loss of stability
that is not a period doubling (or the end of the last stable continued branch) is where the
grid can no longer find a stable orbit (D, chaos, is no continuation event).

`python -m paper.orbits --quick` computes into `data/reproduction/<level>/orbits.json`
(what was found, with its evidence) and writes the fragment `orbits.md` beside it;
`python -m paper` includes that fragment in the report. Runs on one core."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

import pgtcore
from pgtcore.continuation import continue_orbit, switch_period_doubling
from pgtcore.errors import FieldError
from pgtcore.vocabulary import Motion

from worker.study import Study

from .claims import CLAIMS, NA, REPRODUCED, Claim
from .evidence import MIN_SHARE, StudyView
from .experiments import VARIANTS, Variant

RESULTS = "orbits.json"
FRAGMENT = "orbits.md"
# Newton's seeds per target: the closest p-returns, no two within SEED_SPACING (inf-norm)
SEEDS = 256
SEED_SPACING = 1e-3
RECORD = 256  # periods iterated from each of up to RECORD_STARTS final states
RECORD_STARTS = 8
PERTURB = 1e-4  # a stable find is confirmed by simulation from a kick of this size (every direction alike)
SETTLE = 2000  # periods
ENOUGH = 4  # distinct orbits of one target after which Newton stops trying seeds
SAME_ORBIT = 1e-6  # two converged orbits closer than this (relative, inf-norm) on a cycle point are one
SHOOT = dict(newton_iters=12, newton_tol=1e-10)
FIG10_MODEL_START = 0.0025  # Fig. 10's eps scan starts here (examples/paper/*/fig10_eps.yaml)
FIG10_RANGE = (0.0025, 0.1)
FIG10_OMEGA = 2.7
Say = Callable[[str], None]


@dataclass
class Found:
    """One orbit found by Newton: its point at t = 0, Floquet multipliers and residual."""

    state: list[float]
    multipliers: list[tuple[float, float]]
    residual: float
    radius: float
    seed_rank: int  # which seed (by closeness of return) converged to it
    # stable ones only: the distance to the cycle after SETTLE periods from a PERTURB kick
    settled: float | None = None


@dataclass
class Search:
    claim: str
    where: str
    statement: str
    experiment: str
    scan: str
    value: float
    period: int
    wanted: int  # distinct orbits of that period the claim names here
    stored: int  # stable ones the study's attractors hold at the value
    seeds: int = 0
    converged: int = 0  # seeds Newton converged from (any period dividing p)
    orbits: list[Found] = field(default_factory=list)
    continued: dict[str, Any] = field(default_factory=dict)  # from the nearest stored stable orbit
    window: dict[str, Any] = field(default_factory=dict)  # the least unstable find continued both ways
    seconds: float = 0.0


@dataclass
class Onsets:
    variant: str
    label: str
    events: list[dict[str, Any]]  # every located event on the continued branches, in order
    points: dict[str, Any]  # A, B, C, loss: {value, kind, ...} or None
    grid: dict[str, float | None] | None  # the grid study's onsets, where it is stored
    branches: list[dict[str, Any]]
    seconds: float = 0.0


def _multipliers(m: np.ndarray) -> list[tuple[float, float]]:
    return [(float(z.real), float(z.imag)) for z in m]


def _radius(found: Found) -> float:
    return found.radius


# -- seeds and Newton ------------------------------------------------------------------------
NEIGHBOURS = 2  # scan values on each side whose cells' final states seed Newton too


def _cells(view: StudyView, value: float) -> np.ndarray:
    """Final states of every cell at the scan value (each of its duplicate entries) and at the
    NEIGHBOURS nearest other values on either side (the same attractors, slightly moved)."""
    fs = view.ds.final_state.values.reshape(len(view.values), -1, view.ds.sizes["state"])
    distinct = np.unique(view.values)
    k = int(np.argmin(np.abs(distinct - value)))
    near = distinct[max(0, k - NEIGHBOURS): k + NEIGHBOURS + 1]
    near = sorted(near, key=lambda v: abs(v - value))  # the value's own cells first
    rows = np.concatenate([np.nonzero(view.values == v)[0] for v in near])
    states = np.concatenate([fs[k] for k in rows])
    return states[np.isfinite(states).all(axis=1)]


def seeds(params: pgtcore.Params, cells: np.ndarray, period: int, n: int, settings: dict) -> tuple[np.ndarray, np.ndarray]:
    """Up to n seeds for a period-`period` orbit ranked by their return distance
    |P^p(x) - x|_inf: points of records of RECORD periods from up to RECORD_STARTS of the cells
    (spread over them), and every cell's own final state. Returns (seeds, distances)."""
    pool, dist = [], []
    starts = cells[np.linspace(0, len(cells) - 1, min(RECORD_STARTS, len(cells))).astype(int)] if len(cells) else cells
    for x in starts:
        rec = np.vstack([x[None], pgtcore.stroboscopic(params, x[None], RECORD + period, **settings)])
        rec = rec[np.isfinite(rec).all(axis=1)]
        if len(rec) > period:
            pool.append(rec[:-period])
            dist.append(np.abs(rec[period:] - rec[:-period]).max(axis=1))
    others = [c for c in cells if not any(np.array_equal(c, s) for s in starts)]
    for x in others[: 4 * n]:
        y = pgtcore.stroboscopic(params, x[None], period, **settings)[-1]
        if np.isfinite(y).all():
            pool.append(x[None])
            dist.append(np.array([np.abs(y - x).max()]))
    if not pool:
        return np.empty((0, cells.shape[1] if cells.ndim == 2 else 0)), np.empty(0)
    points, d = np.vstack(pool), np.concatenate(dist)
    chosen: list[int] = []
    for i in np.argsort(d, kind="stable"):
        if all(np.abs(points[i] - points[j]).max() > SEED_SPACING for j in chosen):
            chosen.append(int(i))
            if len(chosen) == n:
                break
    return points[chosen], d[chosen]


def least_period(cycle: np.ndarray, period: int) -> int:
    scale = max(1.0, float(np.abs(cycle).max()))
    for d in range(1, period):
        if period % d == 0 and np.abs(cycle[d] - cycle[0]).max() / scale < SAME_ORBIT:
            return d
    return period


def _same(a: np.ndarray, cycle: np.ndarray) -> bool:
    scale = max(1.0, float(np.abs(a).max()))
    return bool((np.abs(cycle - a[None]).max(axis=1) / scale < SAME_ORBIT).any())


def newton_search(params: pgtcore.Params, candidates: np.ndarray, period: int, settings: dict,
                  enough: int = ENOUGH) -> tuple[list[Found], int]:
    """Distinct orbits of least period `period` from the seeds in order; stops after `enough`.
    Returns them (least unstable first) and the number of seeds Newton converged from."""
    found: list[Found] = []
    cycles: list[np.ndarray] = []
    converged = 0
    for rank, x in enumerate(candidates):
        o = pgtcore.shoot(params, x[None], period, **SHOOT, **settings)
        if not o.converged:
            continue
        converged += 1
        if least_period(o.cycle, period) != period or any(_same(o.fixed_point, c) for c in cycles):
            continue
        cycles.append(o.cycle)
        settled = _settle(params, o.fixed_point, o.cycle, settings) if o.stable else None
        found.append(Found(o.fixed_point.tolist(), _multipliers(o.multipliers), float(o.residual),
                           float(o.spectral_radius), rank, settled))
        if len(found) >= enough:
            break
    return sorted(found, key=_radius), converged


def _settle(params: pgtcore.Params, x: np.ndarray, cycle: np.ndarray, settings: dict) -> float:
    """Brute force, independent of Newton: the stroboscopic map iterated SETTLE periods from x
    kicked by PERTURB along the constraint subspace; the end's distance to the cycle."""
    basis = pgtcore.constraint_basis(params.n_planets)
    kick = basis.T @ np.ones(basis.shape[0]) / np.sqrt(basis.shape[0])
    end = pgtcore.stroboscopic(params, (x + PERTURB * kick / np.abs(kick).max())[None], SETTLE, **settings)[-1]
    return float(np.abs(cycle - end[None]).max(axis=1).min()) if np.isfinite(end).all() else float("inf")


def _nearest_stored(view: StudyView, value: float, period: int) -> tuple[float, np.ndarray] | None:
    """The stored stable period-p attractor at the scan value nearest to `value` (not at it)."""
    best: tuple[float, np.ndarray] | None = None
    for v in sorted(set(view.values.tolist()), key=lambda v: abs(v - value)):
        if abs(v - value) <= 1e-12:
            continue
        hit = [a for a in view.attractors(v) if a.motion == Motion.PERIODIC and a.period == period
               and a.state.size and np.isfinite(a.state).all()]
        if hit:
            best = (float(v), max(hit, key=lambda a: a.fraction).state)
            break
    return best


def continue_to(study: Study, view: StudyView, value: float, period: int, settings: dict,
                max_points: int) -> dict[str, Any]:
    """The nearest stored stable period-p orbit continued in the scan parameter towards `value`:
    where it arrives (Newton at exactly `value` from the branch's closest point) or why not."""
    start = _nearest_stored(view, value, period)
    if start is None:
        return {"from": None}
    v0, x0 = start
    targets = study.spec.scan.targets
    p0 = study.base.replace(**{t: v0 for t in targets})
    direction = 1 if value > v0 else -1
    span = abs(value - v0)
    bounds = (min(v0, value) - 0.05 * span, max(v0, value) + 0.05 * span)
    step = max(1e-4, span / 40)
    out: dict[str, Any] = {"from": v0}
    try:
        br = continue_orbit(p0, x0, period, study.spec.scan.name, bounds, direction=direction, ds=step,
                            ds_max=4 * step, ds_min=1e-6, max_points=max_points, **settings)
    except FieldError as err:
        out["failed"] = err.message
        return out
    out["stop"] = br.stop
    out["reached"] = [float(br.values.min()), float(br.values.max())]
    out["events"] = [{"kind": b.kind, "value": float(b.value)} for b in br.bifurcations]
    crossed = (br.values.min() - value) * (br.values.max() - value) <= 0
    if crossed:
        k = int(np.argmin(np.abs(br.values - value)))
        p = study.base.replace(**{t: value for t in targets})
        o = pgtcore.shoot(p, br.states[k][None], period, **SHOOT, **settings)
        if o.converged:
            out["at"] = {"radius": float(o.spectral_radius), "multipliers": _multipliers(o.multipliers[:3])}
    return out


WINDOW = 0.1  # the least unstable find is continued this share of the study's scan range each way
WINDOW_POINTS = 40


def stable_window(study: Study, view: StudyView, value: float, period: int, x: np.ndarray,
                  settings: dict) -> dict[str, Any]:
    """The least unstable orbit found, continued both ways over +-WINDOW of the scan range: the
    parameter intervals where it is stable (where the paper's orbit would be an attractor)."""
    half = WINDOW * float(np.ptp(view.values))
    bounds = (max(value - half, float(view.values.min())), min(value + half, float(view.values.max())))
    p = study.base.replace(**{t: value for t in study.spec.scan.targets})
    out: dict[str, Any] = {"bounds": list(bounds), "stable": [], "reached": [value, value], "stops": []}
    step = half / 20
    for direction in (1, -1):
        try:
            br = continue_orbit(p, x, period, study.spec.scan.name, bounds, direction=direction, ds=step,
                                ds_max=2 * step, max_points=WINDOW_POINTS, **settings)
        except FieldError as err:
            out["stops"].append(err.message)
            continue
        out["stops"].append(br.stop)
        out["reached"] = [min(out["reached"][0], float(br.values.min())), max(out["reached"][1], float(br.values.max()))]
        if br.stable.any():
            v = br.values[br.stable]
            out["stable"].append([float(v.min()), float(v.max())])
        out["min_radius"] = min(out.get("min_radius", np.inf), float(br.spectral_radius.min()))
    return out


# -- which orbits are missing ----------------------------------------------------------------
def targets(view_of: Callable[[str], StudyView | None], verdict: Callable[[Claim], str]) -> list[Search]:
    """The periodic responses each claim names that are not reproduced and that the study's
    attractors at that value lack (counted: two P4 named, one stored: one missing)."""
    out = []
    for c in CLAIMS:
        if not c.orbits or verdict(c) in (REPRODUCED, NA):
            continue
        view = view_of(c.experiment)
        if view is None:
            continue
        for value, period, wanted in c.orbits:
            stored = Counter(a.period for a in view.main(value) if a.motion == Motion.PERIODIC)[period]
            if stored < wanted:
                out.append(Search(c.id, c.where, c.statement, c.experiment, view.scan_name, value, period, wanted,
                                  stored))
    return out


def run_searches(searches: list[Search], view_of: Callable[[str], StudyView], n_seeds: int, max_points: int,
                 say: Say) -> list[Search]:
    for s in searches:
        started = time.perf_counter()
        view = view_of(s.experiment)
        study = Study.from_spec(view.spec)
        settings = _orbit_settings(study)
        params = study.base.replace(**{t: s.value for t in study.spec.scan.targets})
        cands, _ = seeds(params, _cells(view, s.value), s.period, n_seeds, settings)
        s.seeds = len(cands)
        s.orbits, s.converged = newton_search(params, cands, s.period, settings)
        s.continued = continue_to(study, view, s.value, s.period, settings, max_points)
        if s.orbits and s.orbits[0].radius >= 1.0:
            s.window = stable_window(study, view, s.value, s.period, np.array(s.orbits[0].state), settings)
        s.seconds = time.perf_counter() - started
        say(f"  {s.claim} {s.scan} {s.value:g} P{s.period}: {len(s.orbits)} orbit(s) from {s.seeds} seeds "
            f"({s.seconds:.1f} s)")
    return searches


def _orbit_settings(study: Study) -> dict:
    """The study's integration settings (step grid, event location, bound, subspace) without
    Newton's, which SHOOT sets."""
    settings = dict(study.spec.integration.kernel_settings())
    return {k: v for k, v in settings.items() if k not in ("newton_iters", "newton_tol")}


# -- Fig. 10's A-D by continuation -------------------------------------------------------------
def fig10_onsets(variant: Variant, grid: dict[str, float | None] | None, max_points: int) -> Onsets:
    started = time.perf_counter()
    p = pgtcore.Params(**pgtcore.preset_fields(variant.model), **dict(variant.params), omega=FIG10_OMEGA,
                       eps1=FIG10_MODEL_START, eps2=FIG10_MODEL_START)
    settings = dict(variant.integration)
    x = pgtcore.stroboscopic(p, pgtcore.initial_states(p, [1.0], [0.0]), 600)[-1]
    steps = dict(ds=0.002, ds_max=0.005, max_points=max_points)
    events: list[dict[str, Any]] = []
    branches: list[dict[str, Any]] = []
    points: dict[str, Any] = {"A": None, "B": None, "C": None, "loss": None}
    queue: list[tuple[int, Any]] = []
    try:
        br = continue_orbit(p, x, 1, "eps", FIG10_RANGE, direction=1, **steps, **settings)
    except FieldError as err:
        return Onsets(variant.key, variant.label, [], points, grid, [{"failed": err.message}],
                      time.perf_counter() - started)
    queue.append((1, br))
    while queue:
        period, br = queue.pop(0)
        stable = br.values[br.stable]
        branches.append({"period": period, "from": float(br.values[0]), "to": float(br.values[-1]), "stop": br.stop,
                         "points": len(br), "stable": [float(stable.min()), float(stable.max())] if len(stable) else None})
        for b in br.bifurcations:
            row = {"period": period, "kind": b.kind, "value": float(b.value), "tolerance": float(b.tolerance)}
            if b.kind == "grazing":
                row.update(mesh=int(b.evidence["mesh"]), level=int(b.evidence["level"]))
            if b.kind in ("period-doubling", "neimark-sacker", "fold", "branch-point"):
                mu = b.evidence.get("multiplier", [np.nan, np.nan])
                row.update(multiplier=[float(mu[0]), float(mu[1])])
            events.append(row)
        # the stability events of a branch that is stable where it starts (its first loss)
        # stable from its start (a switched branch starts at |mu| = 1: judged one point in)
        stable_start = bool(br.stable[min(1, len(br) - 1)])
        first_loss = next((b for b in br.bifurcations if b.kind in ("period-doubling", "neimark-sacker", "fold",
                                                                      "branch-point")), None)
        if stable_start and first_loss is not None and first_loss.kind == "period-doubling" and period < 8:
            if period == 1 and points["B"] is None:
                points["B"] = {"value": float(first_loss.value)}
            p2 = p.replace(eps1=first_loss.value, eps2=first_loss.value)
            try:
                queue.append((2 * period, switch_period_doubling(p2, first_loss, "eps", FIG10_RANGE, **steps,
                                                                 **settings)))
            except FieldError as err:
                branches.append({"period": 2 * period, "failed": err.message})
        elif stable_start and first_loss is not None:
            points["loss"] = {"value": float(first_loss.value), "kind": first_loss.kind, "period": period}
        elif stable_start and len(stable):
            points["loss"] = {"value": float(stable.max()), "kind": f"end ({br.stop})", "period": period}
        graze = [b for b in br.bifurcations if b.kind == "grazing" and b.evidence["level"] == 1]
        if period == 1 and graze:
            points["A"] = {"value": float(graze[0].value), "mesh": int(graze[0].evidence["mesh"])}
        if period == 2 and br.bifurcations:
            g = next((b for b in br.bifurcations if b.kind == "grazing"), None)
            if g is not None:
                points["C"] = {"value": float(g.value), "mesh": int(g.evidence["mesh"]), "level": int(g.evidence["level"])}
    return Onsets(variant.key, variant.label, events, points, grid, branches, time.perf_counter() - started)


# -- the whole computation and its fragment ----------------------------------------------------
def compute(data: Path, level: str, *, n_seeds: int = SEEDS, variants: tuple[str, ...] | None = None,
            max_points: int = 120, say: Say = print) -> dict[str, Any]:
    from .claims import onsets
    from .verdicts import contexts, judge

    started = time.perf_counter()
    ctx = contexts(data, level)
    base = ctx.get("table1")
    searches: list[Search] = []
    if base is not None:
        view_of = lambda e: base.views.get(e)  # noqa: E731
        searches = targets(view_of, lambda c: judge(base, c).verdict)
        say(f"{len(searches)} missing periodic responses under table1")
        run_searches(searches, view_of, n_seeds, max_points, say)  # type: ignore[arg-type]
    rows = []
    for v in VARIANTS:
        if variants is not None and v.key not in variants:
            continue
        grid = None
        if v.key in ctx and "fig10_eps" in ctx[v.key].views:
            try:
                grid = onsets(ctx[v.key].views["fig10_eps"])
            except KeyError:  # an interrupted study, not labelled yet
                grid = None
        row = fig10_onsets(v, grid, max_points)
        say(f"  Fig. 10 {v.key}: {row.points} ({row.seconds:.1f} s)")
        rows.append(row)
    return {"level": level, "seeds": n_seeds, "seconds": time.perf_counter() - started,
            "searches": [asdict(s) for s in searches], "onsets": [asdict(r) for r in rows]}


def _mu(m: list) -> str:
    z = complex(*m)
    return f"{z.real:.3g}" if abs(z.imag) <= 1e-9 * max(1.0, abs(z)) else f"{z.real:.3g} {'+' if z.imag >= 0 else '-'} {abs(z.imag):.3g}i"


def _describe(s: dict) -> str:
    n = len(s["orbits"])
    if not n:
        return f"no P{s['period']} found from {s['seeds']} seeds"
    best = s["orbits"][0]
    stable = best["radius"] < 1.0
    lead = ", ".join(_mu(m) for m in best["multipliers"][:2])
    many = f"{n}{'+' if n >= ENOUGH else ''} distinct" if n > 1 else "one"
    check = ""
    if stable and best.get("settled") is not None:
        ok = best["settled"] < 1e-6
        check = (f"; {'confirmed' if ok else 'NOT confirmed'} by simulation: {SETTLE} periods from a {PERTURB:g} kick "
                 f"end {best['settled']:.1e} from it")
    return (f"P{s['period']} exists ({many} from {s['seeds']} seeds); the least unstable is "
            f"{'**stable**' if stable else 'unstable'}: |mu|max {best['radius']:.3g}, leading multipliers {lead}{check}")


def _continued(s: dict) -> str:
    c = s["continued"]
    if not c or c.get("from") is None:
        return "no stored stable P%d in the study" % s["period"]
    head = f"from the stored P{s['period']} at {c['from']:g}"
    if "failed" in c:
        return f"{head}: {c['failed']}"
    kinds = Counter(e["kind"] for e in c.get("events", []))
    ev = ", ".join(f"{k} x{n}" if n > 1 else k for k, n in kinds.items()) or "no events"
    if "at" in c:
        at = c["at"]
        word = "stable" if at["radius"] < 1 else "unstable"
        return f"{head}: reaches {s['value']:g} {word}, |mu|max {at['radius']:.3g} ({ev})"
    lo, hi = c["reached"]
    return f"{head}: does not reach {s['value']:g}, the branch spans {lo:.4g}..{hi:.4g}, stop {c['stop']} ({ev})"


def _window(s: dict) -> str:
    w = s.get("window") or {}
    if not w:
        return ""
    lo, hi = w["reached"]
    if w["stable"]:
        spans = ", ".join(f"{a:.4g}..{b:.4g}" for a, b in w["stable"])
        return f"continued over {lo:.4g}..{hi:.4g}: **stable on {spans}**"
    return f"continued over {lo:.4g}..{hi:.4g}: never stable (least |mu|max {w.get('min_radius', float('nan')):.3g})"


def _point(p: dict | None, key: str = "value") -> str:
    return "-" if p is None else f"{p[key]:.5g}"


MESHES = "sun-planet mesh {i} / ring-planet mesh {j}"


def _mesh(m: int, n: int = 3) -> str:
    return f"sun {m + 1}" if m < n else f"ring {m - n + 1}"


def fragment(results: dict) -> list[str]:
    """The report section, from what `compute` stored."""
    lines: list[str] = []
    w = lines.append
    w("## The paper's periodic responses that the grid does not find: do the orbits exist?")
    w("")
    w(f"Computed by `python -m paper.orbits --{results['level']}` in {results['seconds'] / 60:.1f} min on one core "
      "(`paper/orbits.py`). For each periodic response a claim names that the table1 study lacks at that value: "
      f"Newton on P^p (`pgtcore.shoot`, residual <= {SHOOT['newton_tol']:g}) from up to {results['seeds']} seeds, the "
      f"closest p-returns |P^p(x) - x| among the study's own final states and a {RECORD}-period record from up to "
      f"{RECORD_STARTS} of them (unstable orbits lie in a chaotic set's near-returns); an orbit counts if its least "
      f"period is p and it is not a shift of one found before; Newton stops after {ENOUGH} distinct orbits. The least "
      "unstable one is given with its Floquet multipliers (on the constraint subspace, by modulus). Where the study "
      "stores a stable orbit of that period at another value, it is continued (`pgtcore.continuation`) to the "
      f"paper's value; an unstable find is continued both ways over +-{WINDOW:.0%} of the scan range "
      f"({WINDOW_POINTS} points a way) to show where, if anywhere near, it is stable.")
    w("")
    w("| claim | the paper says | at | period | Newton from the study's seeds | the least unstable find continued | continued from the nearest stored stable orbit | time |")
    w("|---|---|---|---|---|---|---|---|")
    for s in results["searches"]:
        w(f"| {s['claim']} | {s['statement']} | {s['scan']} = {s['value']:g} | P{s['period']}"
          f"{' (x%d)' % s['wanted'] if s['wanted'] > 1 else ''} | {_describe(s)} | {_window(s) or '-'} | {_continued(s)} | {s['seconds']:.0f} s |")
    w("")
    found = [s for s in results["searches"] if s["orbits"]]
    stable = [s for s in found if s["orbits"][0]["radius"] < 1]
    confirmed = [s for s in stable if (s["orbits"][0].get("settled") or np.inf) < 1e-6]
    w(f"Of {len(results['searches'])} missing responses, an orbit of the named period exists near the paper's value "
      f"for {len(found)}: {len(stable)} of them stable by their multipliers, {len(confirmed)} of these confirmed by "
      f"simulation ({', '.join(s['claim'] for s in confirmed) or 'none'}: attractors the grid's initial values miss, "
      f"or reach from under the {MIN_SHARE:.0%} share a claim counts), {len(found) - len(stable)} unstable (there the "
      f"paper's periodic response is no attractor of the model, only an unstable orbit of that period); for "
      f"{len(results['searches']) - len(found)} none was found from the seeds.")
    w("")
    w("### Fig. 10's points A-D by continuation under each variant")
    w("")
    w(f"The period-1 orbit at omega {FIG10_OMEGA:g}, eps {FIG10_MODEL_START:g} continued up in eps to "
      f"{FIG10_RANGE[1]:g}, each period doubling on a branch stable before it switched onto (up to P8). A: the first "
      "grazing of +D on the P1 branch (a mesh starts to separate); B: its first period doubling; C: the first grazing "
      "on the doubled branch; 'stable orbits end': the first loss of stability that is not a period doubling, or the "
      "end of the last stable branch. D (chaos) is no continuation event: after 'stable orbits end' the grid finds "
      "no stable orbit of these branches. Grid: `onsets` of the stored fig10_eps study of the variant (scan step "
      "0.0025).")
    w("")
    w("| variant | A (mesh) | B | C (mesh, level) | stable orbits end (kind) | grid A | grid B | grid C | grid D | events on the branches | time |")
    w("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in results["onsets"]:
        pts, g = r["points"], r["grid"]
        a = "-" if pts["A"] is None else f"{pts['A']['value']:.5g} ({_mesh(pts['A']['mesh'])})"
        c = "-" if pts["C"] is None else (f"{pts['C']['value']:.5g} ({_mesh(pts['C']['mesh'])}, "
                                          f"{'+D' if pts['C']['level'] > 0 else '-D'})")
        loss = "-" if pts["loss"] is None else f"{pts['loss']['value']:.5g} (P{pts['loss']['period']} {pts['loss']['kind']})"
        grid = ["n/a"] * 4 if g is None else [_point(None) if g[k] is None else f"{g[k]:g}" for k in "ABCD"]
        ev = "; ".join(f"P{e['period']} {e['kind']} {e['value']:.5g}" + (f" ({_mesh(e['mesh'])} {'+D' if e['level'] > 0 else '-D'})"
                                                                         if e["kind"] == "grazing" else "")
                       + (f" (mu {_mu(e['multiplier'])})" if "multiplier" in e else "")
                       for e in r["events"][:8])
        more = f"; ... {len(r['events']) - 8} more" if len(r["events"]) > 8 else ""
        w(f"| {r['label']} | {a} | {_point(pts['B'])} | {c} | {loss} | " + " | ".join(grid) + f" | {ev}{more} | "
          f"{r['seconds']:.0f} s |")
    w("")
    return lines


def write(data: Path, level: str, results: dict) -> Path:
    folder = data / level
    folder.mkdir(parents=True, exist_ok=True)
    (folder / RESULTS).write_text(json.dumps(results, indent=1))
    out = folder / FRAGMENT
    out.write_text("\n".join(fragment(results)) + "\n")
    return out


def section(data: Path, level: str) -> list[str]:
    """The fragment for the report: redrawn from the stored results, empty if none."""
    path = data / level / RESULTS
    if not path.exists():
        return []
    return fragment(json.loads(path.read_text()))


def main(argv: list[str] | None = None) -> int:
    from .experiments import DEFAULT_DATA

    ap = argparse.ArgumentParser(prog="python -m paper.orbits", description=__doc__.split("\n\n")[0])
    ap.add_argument("--level", choices=("quick", "full", "smoke"), default="quick")
    ap.add_argument("--quick", dest="level", action="store_const", const="quick")
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--seeds", type=int, default=SEEDS)
    ap.add_argument("--variants", help="comma-separated variants for Fig. 10's A-D (default: all)")
    args = ap.parse_args(argv)
    variants = tuple(x.strip() for x in args.variants.split(",")) if args.variants else None
    results = compute(args.data, args.level, n_seeds=args.seeds, variants=variants,
                      say=lambda m: print(m, file=sys.stderr))
    print(write(args.data, args.level, results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
