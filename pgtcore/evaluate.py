"""`evaluate`: many cells at one parameter set, integrated, resolved and classified with
their evidence; `settle_batch`, the staged chaos verdict over a batch."""

from __future__ import annotations

import dataclasses
import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields
from typing import Callable, Iterator

import numba
import numpy as np

from . import _kernel as K
from .errors import FieldError
from .integration import Integration, Prepared, kernel_settings, prepare
from .params import Params
from .states import check_states, state_basis

KNOWN_ORBITS = 16  # stable orbits a serial batch offers to its later cells
MAX_SECTIONS = K.MAX_SECTIONS  # Pi_s / Pi_b crossings kept per cell


# a thread's share of a parallel call, in parts: the cells' costs are heavy-tailed (a
# transient can take 100x a periodic cell), so many parts per thread keep the threads busy
PARTS_PER_THREAD = 8


def _threads(threads: int | None) -> int:
    return max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)) if threads else numba.config.NUMBA_NUM_THREADS


def _parts(cells: int, threads: int, lanes: int) -> list[tuple[int, int]]:
    """Contiguous row ranges of a call on `threads` threads: one per thread where each fills
    the lockstep kernel's lanes (its cells keep refilling them), else PARTS_PER_THREAD per
    thread (parts too small for the lanes run the scalar period: the same arithmetic)."""
    if threads <= 1 or cells <= 1:
        return [(0, cells)]
    count = threads if lanes and cells // lanes >= threads else min(cells, threads * PARTS_PER_THREAD)
    return [(p * cells // count, (p + 1) * cells // count) for p in range(count)]


@dataclass(frozen=True)
class Evaluation:
    """Per-cell results of `evaluate`; also readable as a mapping (`result["dsr"]`).

    Mesh index m: 0..N-1 sun-planet meshes s1..sN, N..2N-1 planet-ring meshes r1..rN.
    For a periodic cell every rate is over exactly one cycle of the converged orbit and
    the Poincare points are the orbit's; otherwise over the recorded window.
    """

    poincare: np.ndarray  # (cells, n_record, 4N) states at t = k T (Eq. 38)
    period: np.ndarray  # (cells,) int, n of a period-n response, 0 otherwise
    motion: np.ndarray  # (cells,) int8, pgtcore.Motion codes
    reason: np.ndarray  # (cells,) int8, pgtcore.Reason: why a cell is undetermined
    lyapunov: np.ndarray  # (cells,) largest exponent per unit time (from the multipliers if periodic)
    lyapunov_err: np.ndarray  # (cells,) its standard error over the record (NaN if periodic)
    multipliers: np.ndarray  # (cells, 2N + 2) complex Floquet multipliers of the orbit, by modulus
    spectral_radius: np.ndarray  # (cells,) largest |multiplier| (NaN if not periodic)
    residual: np.ndarray  # (cells,) Newton residual |P^p(x) - x| / max(1, |x|)
    orbit_distance: np.ndarray  # (cells,) distance of the cell from its orbit when assigned (relative)
    captured: np.ndarray  # (cells,) bool: assigned through an orbit found by an earlier cell
    dsr: np.ndarray  # (cells,) Eq. (45) for mesh s1
    dir: np.ndarray  # (cells,) Eq. (42) for mesh s1
    bdir: np.ndarray  # (cells,) Eq. (46) for mesh s1
    separation: np.ndarray  # (cells,) bool: time spent with |x_s1| < D1 (Pi_s crossed)
    backside: np.ndarray  # (cells,) bool: time spent with x_s1 <= -D1 (Pi_b crossed)
    n_separation: np.ndarray  # (cells,) crossings of Pi_s (x_s1 = D1) over the record or cycle
    n_backside: np.ndarray  # (cells,) crossings of Pi_b (x_s1 = -D1)
    sections: np.ndarray  # (cells, MAX_SECTIONS, 4): section (+1 Pi_s, -1 Pi_b), period, phase t/T, v_s1
    xs1_min: np.ndarray  # (cells,)
    xs1_max: np.ndarray  # (cells,)
    graze_distance: np.ndarray  # (cells,) closest interior extremum of x_s1 to +-D1
    grazing: np.ndarray  # (cells,) bool: periodic orbit whose extremum touches +-D1 (graze_tol)
    dsr_mesh: np.ndarray  # (cells, 2N) DSR of every mesh
    dir_mesh: np.ndarray  # (cells, 2N)
    bdir_mesh: np.ndarray  # (cells, 2N)
    final_state: np.ndarray  # (cells, 4N) state at the end of the record (on the orbit if periodic)
    transient_periods: np.ndarray  # (cells,) periods integrated: a periodic cell's capture time; otherwise (shooting) the time of final_state, the end of the last record
    record_periods: np.ndarray  # (cells,) periods the rates are taken over
    work: np.ndarray  # (cells,) integration work in state-period equivalents (tangents count)
    steps: np.ndarray  # (cells,) RK4 steps, work x grid steps per period (event redos not counted)
    steps_per_period: int  # grid steps per period actually used (after the natural-period bound)
    # set by settle_batch (defaults otherwise): how the cell's asymptotic fate is known
    fate: np.ndarray | None = None  # (cells,) int8 vocabulary.Fate
    horizon: np.ndarray | None = None  # (cells,) predictability horizon in periods (NaN: never chaotic)
    chaos_onset: np.ndarray | None = None  # (cells,) start of the first chaotic record (-1: none)
    chaos_box: np.ndarray | None = None  # (cells, 4) the record's box in (x_s1, v_s1) past the horizon
    fate_entry: np.ndarray | None = None  # (cells,) the period it was judged past its horizon at (-1: never)
    # (cells,) int8: 1 for a periodic cell on the planet-symmetric invariant subspace, stable
    # within it but not to planet-asymmetric perturbations (its multipliers say how unstable)
    invariant: np.ndarray | None = None
    # (cells,) rotation number of the map on a quasi-periodic cell's invariant curve (NaN otherwise)
    rotation: np.ndarray | None = None

    def __post_init__(self) -> None:
        cells = len(self.period)
        defaults = {"fate": np.zeros(cells, dtype=np.int8), "horizon": np.full(cells, np.nan),
                    "chaos_onset": np.full(cells, -1, dtype=np.int64), "chaos_box": np.full((cells, 4), np.nan),
                    "fate_entry": np.full(cells, -1, dtype=np.int64),
                    "invariant": np.zeros(cells, dtype=np.int8), "rotation": np.full(cells, np.nan)}
        for name, value in defaults.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)

    def __getitem__(self, key: str) -> np.ndarray:
        return getattr(self, key)

    def keys(self) -> list[str]:
        return [f.name for f in fields(self)]

    def __iter__(self) -> Iterator[str]:
        return iter(self.keys())

    def __len__(self) -> int:
        return len(self.period)


class KnownOrbits:
    """Stable orbits found by earlier cells, offered to later ones; pass the same object to
    successive `evaluate(..., parallel=False)` calls on slices of one block (same params and
    settings) to keep sharing across the slices."""

    def __init__(self, n_planets: int, largest_period: int, capacity: int = KNOWN_ORBITS) -> None:
        self.points = np.zeros((capacity, largest_period, 4 * n_planets))
        self.periods = np.zeros(capacity, dtype=np.int64)
        self.count = np.zeros(1, dtype=np.int64)

    def __len__(self) -> int:
        return int(self.count[0])


def evaluate(
    params: Params,
    y0: np.ndarray,
    *,
    threads: int | None = None,
    parallel: bool = True,
    known_orbits: KnownOrbits | None = None,
    settle: bool = True,
    torus_look: bool = True,
    **settings: object,
) -> Evaluation:
    """Integrate, resolve and classify a batch of cells (rows of `y0`) at one parameter set.

    Keyword settings are fields of `Integration` (method, n_transient, transient_budget,
    n_record, steps_per_period, tolerances, ...). `parallel`: cells run on `threads` threads
    (default: Numba's thread count) in contiguous parts, each a serial kernel call with the
    GIL released (cells are independent there); with `parallel=False` they run serially on the
    calling thread, which is what a Dask worker thread wants, and (scalar kernel) stable
    orbits found by earlier cells are offered to later ones (`share_orbits`). `kernel="lockstep"`
    runs `lanes` cells at a time in SIMD lockstep (its cells are independent).

    `settle` applies the staged chaos verdict (see `settle_batch`) to the batch; evaluating a
    block in slices, call each slice with `settle=False` and the same `known_orbits`, then
    `settle_batch` once on the concatenated result: the same as one call on the whole block.

    `torus_look`: a cell whose shooting found only unstable orbits ends at the first probe
    whose record is recurrent (an inconclusive exponent, no repeat), undetermined with
    Reason.UNSTABLE_ONLY before its budget; `settle_batch` gives it the torus test there and
    integrates it on to the budget (without the look) if the test fails.
    """
    cfg = Integration(**settings)  # type: ignore[arg-type]
    y0 = check_states(params, y0)
    prep = prepare(params, cfg)
    icfg, fcfg = kernel_settings(cfg, torus_look)
    n = params.n_planets
    cells = y0.shape[0]
    nd = 4 * n
    basis = state_basis(params, cfg, y0)
    d = basis.shape[0]
    poincare = np.empty((cells, cfg.n_record, nd))
    stats = np.zeros((cells, K.n_stats(n)))
    sec = np.full((cells, K.MAX_SECTIONS, 4), np.nan)
    mult = np.full((cells, d, 2), np.nan)
    final = np.empty((cells, nd))
    info = np.zeros((cells, K.N_INFO))
    if known_orbits is None:
        known_orbits = KnownOrbits(n, cfg.largest_period, KNOWN_ORBITS if (cfg.share_orbits and not parallel) else 0)
    elif known_orbits.points.shape[1:] != (cfg.largest_period, nd):
        raise ValueError("known_orbits: made for another number of planets or largest period")
    known_pts, known_p, known_n = known_orbits.points, known_orbits.periods, known_orbits.count
    no_pts, no_p, no_n = known_pts[:0], known_p[:0], np.zeros_like(known_n)  # no orbits offered

    def run_part(start: np.ndarray, out: list[np.ndarray], share: bool) -> None:
        if cfg.lockstep and K.runs_in_lanes(len(start), cfg.lanes):
            K.integrate_lockstep(n, start, icfg, fcfg, basis, prep.g, prep.model, prep.model_lin, *out)
        elif share:
            K.integrate_batch_serial(n, start, icfg, fcfg, basis, prep.g, prep.model, prep.model_lin, known_pts,
                                     known_p, known_n, *out)
        else:  # on threads, or too few cells for the lanes: the scalar period they would run
            K.integrate_batch_serial(n, start, icfg, fcfg, basis, prep.g, prep.model, prep.model_lin, no_pts,
                                     no_p, no_n, *out)

    out = [poincare, stats, sec, mult, final, info]
    workers = _threads(threads) if parallel else 1
    parts = _parts(cells, workers, cfg.lanes if cfg.lockstep else 0)
    if len(parts) == 1:
        run_part(y0, out, not parallel and not cfg.lockstep)
    else:  # the kernels release the GIL: the parts run at once, each on its own rows
        with ThreadPoolExecutor(min(len(parts), workers)) as pool:
            for done in [pool.submit(run_part, y0[a:b], [o[a:b] for o in out], False) for a, b in parts]:
                done.result()
    if d < 2 * n + 2:  # the symmetric subspace: its 4 multipliers, the rest unknown
        mult = np.concatenate([mult, np.full((cells, 2 * n + 2 - d, 2), np.nan)], axis=1)
    ev = _assemble(n, cfg, prep, poincare, stats, sec, mult, final, info)
    if settle and cfg.method == "shooting":
        ev = settle_batch(params, ev, known_orbits=known_orbits, parallel=parallel, threads=threads, **settings)
    return ev


def settle_batch(params: Params, ev: Evaluation, *, known_orbits: KnownOrbits | None = None, parallel: bool = False,
                 threads: int | None = None, slice_cells: int | None = None,
                 between_slices: Callable[[], None] | None = None, follow_share: float | None = None,
                 **settings: object) -> Evaluation:
    """Chaos verdicts that hold: the staged rule over a whole batch of cells at one parameter set.

    Where Sect. 4.2's main study lives most cells wander chaotically for hundreds to
    thousands of periods before a periodic orbit captures them, so a chaotic (or
    quasi-periodic) record is first only a provisional verdict. The batch's cells form the
    set whose survival is watched: a cell "escapes" when it is captured by a periodic orbit
    or diverges (pgtcore.survival). A provisional cell judged at time t

    - stands early when the set's escapes have stopped: none in the stage (t/2, t] (a
      stage as long as all time before it) although the earlier escape rate made one
      likely (`survival.escapes_stopped`, 5 % level): the plateau of the survival curve
      that a coexisting chaotic attractor leaves;
    - otherwise goes on from its final state (the trajectory itself) to min(2 t, budget)
      and is judged again; a cell that escapes meanwhile is classified by where it goes,
      with its whole transient;
    - at the budget stands when no cell of the set escaped in (t/2, t]; if the set still
      escapes there, the cell is UNDETERMINED with Reason.TRANSIENT: a chaotic transient
      the budget cannot tell from an attractor. Its exponent over the last record stays.

    A set that never escaped gives no early evidence (a long transient and an attractor look
    alike until then), so its cells run to the budget. Counting starts at probe_start: a
    cell captured before it never wandered long enough to be judged chaotic.

    `slice_cells`: a stage advances its cells at most this many per evaluate call (the same
    result: the cells are independent but for the orbits offered, in the same order), with
    `between_slices()` called before each call; it may raise to abandon the batch (a
    cancelled study: most of a chaotic block's work is here, after its first records).

    Past its predictability horizon (`survival.horizon_periods`: ln(1 / eps_machine) /
    lambda periods on the chaotic set, lambda from the cell's own record) a chaotic cell's
    fate no longer depends on its initial value at double precision. Of such cells a share
    `follow_share` of each chaotic set (default fate_samples / cells, at least one per set;
    all with fate_samples = 0) is followed on as the set's samples, the rest stop there
    (`survival.FateRule`); `fate`, `horizon`, `chaos_onset`, `fate_entry` and `chaos_box` say which."""
    from .survival import FateRule, settle_verdicts

    cfg = Integration(**settings)  # type: ignore[arg-type]
    if cfg.method != "shooting":
        return ev
    fields_ = {name: (ev[name].copy() if isinstance(ev[name], np.ndarray) else ev[name]) for name in ev.keys()}

    def advance(rows: np.ndarray, now: int, target: int) -> None:
        # the stage's record ends at the target: probe once, as late as the record allows
        more = dict(settings, n_transient=0, probe_start=max(0, target - now - cfg.n_record),
                    transient_budget=max(1, target - now))
        size = max(1, slice_cells or len(rows))
        parts = []
        for i in range(0, len(rows), size):
            if between_slices is not None:
                between_slices()
            parts.append(evaluate(params, fields_["final_state"][rows[i:i + size]], known_orbits=known_orbits,
                                  parallel=parallel, threads=threads, settle=False, torus_look=False, **more))
        r = {name: np.concatenate([q[name] for q in parts]) for name in fields_
             if isinstance(fields_[name], np.ndarray)}
        before = {name: fields_[name][rows].copy() for name in ("transient_periods", "work", "steps")}
        for name, value in fields_.items():
            if isinstance(value, np.ndarray):
                value[rows] = r[name]
        for name, value in before.items():
            fields_[name][rows] += value

    cells = len(fields_["period"])
    if follow_share is None:
        follow_share = 1.0 if cfg.fate_samples == 0 else min(1.0, cfg.fate_samples / max(cells, 1))
    n = params.n_planets
    poincare = fields_["poincare"]  # updated in place by every stage: the record the rule reads
    fates = FateRule(lyapunov=fields_["lyapunov"], lyapunov_err=fields_["lyapunov_err"], x=poincare[:, :, 0],
                     v=poincare[:, :, n], period_length=2.0 * np.pi / params.omega, record=cfg.n_record,
                     share=float(follow_share))
    settle_verdicts(fields_["motion"], fields_["reason"], fields_["period"], fields_["transient_periods"],
                    cfg.transient_budget, float(min(cfg.probe_start, cfg.transient_budget)), advance, fates)
    early_rotation = _torus_candidates(params, cfg, fields_, advance)
    invariant = _on_invariant_subspace(params, cfg, fields_)
    _resolve_on(params, cfg, fields_, advance, invariant)
    rotation = _on_invariant_curve(params, cfg, fields_)
    rotation = np.where(np.isnan(rotation), early_rotation, rotation)
    # a followed cell the curve test put on a torus after the stages left its chaotic set:
    # the stopped cells' verdict again, with it (FateRule.finish only ever adds leaks)
    fates.finish(fields_["motion"], fields_["reason"], fields_["period"])
    fields_.update(fate=fates.fate, horizon=fates.horizon, chaos_onset=fates.onset, chaos_box=fates.boxes,
                   fate_entry=fates.entry,
                   invariant=invariant, rotation=rotation)
    return Evaluation(**fields_)


# reasons of an undetermined cell that a longer run may settle on a stable orbit
SLOW = (K.R_CONTRACTING, K.R_INCONCLUSIVE, K.R_UNSTABLE_ONLY, K.R_EARLY)


def _on_invariant_subspace(params: Params, cfg: Integration, f: dict) -> np.ndarray:
    """Undetermined cells that sit on a periodic orbit of the planet-symmetric invariant
    subspace (their record repeats, their state has every planet alike bit for bit, the meshes
    are in phase) and whose orbit is stable within the subspace: the kernel's shooting judged
    the orbit in the whole constraint space, found it unstable to planet-asymmetric
    perturbations (UNSTABLE_ONLY) and the cell stopped on it. Such a cell is resolved: periodic,
    on the subspace (`invariant` 1), with the orbit's multipliers in the whole space (the
    transverse ones > 1 say that any asymmetry leaves it). Brute force, which keeps the
    symmetry as bitwise as the kernel, settles the same cells on the same orbit."""
    from .orbits import shoot
    from .torus import repeats

    n = params.n_planets
    invariant = np.zeros(len(f["motion"]), dtype=np.int8)
    candidates = np.flatnonzero((f["motion"] == K.M_UNDETERMINED)
                                & np.isin(f["reason"], (K.R_UNSTABLE_ONLY, K.R_INCONCLUSIVE)))
    if n < 2 or not candidates.size or cfg.subspace == "symmetric":
        return invariant
    try:
        state_basis(params, dataclasses.replace(cfg, subspace="symmetric"))
    except FieldError:  # meshes not in phase: no symmetric subspace is invariant
        return invariant
    settings = {k: getattr(cfg, k) for k in ("steps_per_period", "steps_per_natural_period", "newton_tol",
                                            "newton_iters", "event_location", "bound", "kernel")}
    for i in candidates:
        y = f["final_state"][i]
        if np.ptp(y.reshape(4, n), axis=1).max() != 0.0:
            continue
        p = repeats(f["poincare"][i], cfg.largest_period)
        if p == 0:
            continue
        inside = shoot(params, y, p, subspace="symmetric", **settings)
        if not inside.stable:
            continue
        whole = shoot(params, inside.fixed_point, p, **settings)
        if not whole.converged:
            continue
        d = f["multipliers"].shape[1]
        f["motion"][i], f["reason"][i], f["period"][i] = K.M_PERIODIC, K.R_NONE, p
        f["multipliers"][i] = np.concatenate([whole.multipliers, np.full(d - len(whole.multipliers), np.nan)])[:d]
        f["spectral_radius"][i] = whole.spectral_radius
        f["residual"][i] = inside.residual
        f["lyapunov"][i] = math.log(whole.spectral_radius) / (p * 2.0 * np.pi / params.omega)
        f["lyapunov_err"][i] = np.nan
        invariant[i] = 1
    return invariant


def _curve_test(params: Params, cfg: Integration, f: dict, prep: Prepared, i: int, moving_on: bool = False) -> float:
    """Cell i made quasi-periodic (in place) if its next `torus.RECORD` periods lie on a closed
    invariant curve on which the map rotates (`torus.invariant_curve_evidence`); returns the
    rotation number, NaN if not. The test's periods count in the cell's work and steps. A
    quasi-periodic cell's stored record and state stay the kernel's (on the same curve); with
    `moving_on`, a cell the test refuses is moved to the record's end (its time and state: the
    same steps as the kernel's, so nothing integrated is thrown away)."""
    from .torus import RECORD, invariant_curve_evidence

    # the states at t = k T after the cell's final state (series.stroboscopic's kernel)
    record = np.full((RECORD, f["final_state"].shape[1]), np.nan)
    K.poincare_periods(params.n_planets, f["final_state"][i], RECORD, prep.g, prep.model, prep.model_lin,
                       cfg.event_location, cfg.bound, record)
    f["work"][i] += RECORD
    f["steps"][i] += RECORD * len(prep.grid.tau0)
    evidence = invariant_curve_evidence(record)
    if evidence.quasiperiodic:
        f["motion"][i], f["reason"][i], f["period"][i] = K.M_QUASIPERIODIC, K.R_NONE, 0
        return evidence.rotation
    if moving_on and np.isfinite(record[-1]).all():
        f["final_state"][i] = record[-1]
        f["transient_periods"][i] += RECORD
    return math.nan


def _torus_candidates(params: Params, cfg: Integration, f: dict,
                      advance: Callable[[np.ndarray, int, int], None]) -> np.ndarray:
    """Cells the kernel ended before their budget at a recurrent probe after finding only
    unstable orbits (`torus_look`; their record does not repeat, unlike a cell that sat on an
    unstable orbit): past a Neimark-Sacker point they circle the unstable orbit on an invariant
    curve, which shooting never captures, and ran to the budget before the curve test saw them
    there (Table 1, eps 0.035: 46 of 256 cells from ~830 to 5,064 periods, docs/model.md).

    The same test as at the budget (`_curve_test`) decides them in stages, and its verdict is
    final as it is there: a cell it refuses goes on from the test record's end to twice its
    time (at most the budget, without the look) and is tested again while its record stays
    recurrent. A cell captured meanwhile is periodic; one whose record turned chaotic is a
    chaotic transient (Reason.TRANSIENT), never a chaos verdict, since no stage watched its
    set (as in `_resolve_on`); one that is neither goes on to the budget, as before the look.
    Runs after the staged chaos verdict, which never judged these cells. Returns the rotation
    numbers (NaN elsewhere)."""
    from .torus import LOCKED_Q, REPEAT_TOL, repeats

    rotation = np.full(len(f["motion"]), np.nan)
    budget = cfg.transient_budget
    early = np.flatnonzero((f["motion"] == K.M_UNDETERMINED) & (f["reason"] == K.R_UNSTABLE_ONLY)
                           & (f["transient_periods"] < budget))
    staged = np.array([i for i in early if not repeats(f["poincare"][i], LOCKED_Q, REPEAT_TOL)], dtype=np.int64)
    if not staged.size:
        return rotation
    prep = prepare(params, cfg)

    def on_to(rows: np.ndarray, target: Callable[[int], int]) -> None:
        for now in np.unique(f["transient_periods"][rows]):
            advance(rows[f["transient_periods"][rows] == now], int(now), target(int(now)))
        turned = rows[(f["motion"][rows] == K.M_CHAOTIC) | (f["motion"][rows] == K.M_QUASIPERIODIC)]
        f["motion"][turned], f["reason"][turned], f["period"][turned] = K.M_UNDETERMINED, K.R_TRANSIENT, 0

    rows = staged
    while rows.size:
        for i in rows:
            if not repeats(f["poincare"][i], LOCKED_Q, REPEAT_TOL):
                rotation[i] = _curve_test(params, cfg, f, prep, int(i), moving_on=True)
        going = rows[np.isnan(rotation[rows]) & (f["transient_periods"][rows] < budget)]
        on_to(going, lambda now: min(2 * now, budget))
        going = going[(f["motion"][going] == K.M_UNDETERMINED) & (f["transient_periods"][going] < budget)]
        rows = going[np.isin(f["reason"][going], (K.R_UNSTABLE_ONLY, K.R_INCONCLUSIVE))]
    rest = staged[(f["motion"][staged] == K.M_UNDETERMINED) & (f["reason"][staged] != K.R_TRANSIENT)
                  & (f["transient_periods"][staged] < budget)]
    on_to(rest, lambda now: budget)  # e.g. contracting: on to the budget, as before the look
    return rotation


def _on_invariant_curve(params: Params, cfg: Integration, f: dict) -> np.ndarray:
    """Undetermined cells that the kernel did not call chaotic (inconclusive, or only unstable
    orbits found) and whose next `torus.RECORD` periods lie on a closed invariant curve on which
    the map rotates (`torus.invariant_curve_evidence`, a test that also sees curves the
    kernel's angle test cannot) are quasi-periodic; returns the rotation numbers (NaN elsewhere).
    The record's exponent is not required to be ~0: over 64 periods a torus's finite-time
    exponent reads up to lambda T ~ 0.03 (measured at Table 1, eps 0.035; 0.007 +- 0.006 over
    256), while a chaotic record cannot keep the cyclic order of 512 iterates. Their stored
    record and state stay the kernel's (on the same curve)."""
    rotation = np.full(len(f["motion"]), np.nan)
    candidates = np.flatnonzero((f["motion"] == K.M_UNDETERMINED)
                                & np.isin(f["reason"], (K.R_INCONCLUSIVE, K.R_UNSTABLE_ONLY)))
    if not candidates.size:
        return rotation
    prep = prepare(params, cfg)
    for i in candidates:
        rotation[i] = _curve_test(params, cfg, f, prep, int(i))
    return rotation


def _resolve_on(params: Params, cfg: Integration, f: dict, advance: Callable[[np.ndarray, int, int], None],
                invariant: np.ndarray) -> None:
    """Cells undetermined at transient_budget for a reason other than chaos whose last record
    contracts (lambda T < -chaos_tol: a slow approach to a stable orbit, or shooting that
    found only an unstable orbit beside the stable one the cell approaches) go on, once, to
    resolve_budget. A record with lambda ~ 0 is not approaching anything (a torus, measured at
    eps 0.035 on Table 1: 20,000 periods changed nothing), so it is left as it is. A cell still
    undetermined then keeps its reason; one whose record turned chaotic meanwhile is a chaotic
    transient (Reason.TRANSIENT), never a chaos verdict: no stage watched its set."""
    budget = max(cfg.resolve_budget, cfg.transient_budget)
    lam_t = f["lyapunov"] * 2.0 * np.pi / params.omega
    slow = (f["motion"] == K.M_UNDETERMINED) & np.isin(f["reason"], SLOW) & (invariant == 0)
    slow &= (f["transient_periods"] >= cfg.transient_budget) & (f["transient_periods"] < budget)
    slow &= np.nan_to_num(lam_t, nan=0.0) < -cfg.chaos_tol
    for now in np.unique(f["transient_periods"][slow]):
        rows = np.flatnonzero(slow & (f["transient_periods"] == now))
        advance(rows, int(now), budget)
        turned = rows[(f["motion"][rows] == K.M_CHAOTIC) | (f["motion"][rows] == K.M_QUASIPERIODIC)]
        f["motion"][turned] = K.M_UNDETERMINED
        f["reason"][turned] = K.R_TRANSIENT
        f["period"][turned] = 0


def _assemble(n: int, cfg: Integration, prep: Prepared, poincare: np.ndarray, stats: np.ndarray, sec: np.ndarray,
              mult: np.ndarray, final: np.ndarray, info: np.ndarray) -> Evaluation:
    cells = info.shape[0]
    motion = info[:, K.O_MOTION].astype(np.int8)
    period = info[:, K.O_PERIOD].astype(np.int64)
    times = stats[:, : 6 * n].reshape(cells, 2 * n, 3)
    total = times.sum(axis=2)
    unbounded = motion == K.M_UNBOUNDED
    periodic = motion == K.M_PERIODIC
    with np.errstate(invalid="ignore", divide="ignore"):
        share = times / total[:, :, None]
    share[unbounded] = np.nan
    xs_min = np.where(unbounded, np.nan, stats[:, 6 * n + K.ST_XS1_MIN])
    xs_max = np.where(unbounded, np.nan, stats[:, 6 * n + K.ST_XS1_MAX])
    graze = np.where(unbounded, np.nan, stats[:, 6 * n + K.ST_GRAZE])
    dsr_mesh = share[:, :, K.DRIVE]
    bdir_mesh = share[:, :, K.BACK]
    dir_mesh = share[:, :, K.GAP] + bdir_mesh
    written = np.minimum(stats[:, 6 * n + K.ST_SECTIONS], K.MAX_SECTIONS).astype(np.int64)
    sec[np.arange(K.MAX_SECTIONS)[None, :] >= written[:, None]] = np.nan
    multipliers = mult[:, :, 0] + 1j * mult[:, :, 1]
    work = info[:, K.O_WORK]
    lyap_err = np.where(periodic, np.nan, info[:, K.O_LYAP_ERR])
    return Evaluation(
        poincare=poincare,
        period=period,
        motion=motion,
        reason=info[:, K.O_REASON].astype(np.int8),
        lyapunov=np.where(unbounded, np.nan, info[:, K.O_LYAP]),
        lyapunov_err=lyap_err,
        multipliers=multipliers,
        spectral_radius=np.where(periodic, info[:, K.O_RHO], np.nan),
        residual=np.where(periodic, info[:, K.O_RESIDUAL], np.nan),
        orbit_distance=np.where(periodic, info[:, K.O_DISTANCE], np.nan),
        captured=info[:, K.O_CAPTURED] > 0,
        dsr=dsr_mesh[:, 0].copy(),
        dir=dir_mesh[:, 0].copy(),
        bdir=bdir_mesh[:, 0].copy(),
        separation=(times[:, 0, K.GAP] > 0) & ~unbounded,
        backside=(times[:, 0, K.BACK] > 0) & ~unbounded,
        n_separation=np.where(unbounded, 0, stats[:, 6 * n + K.ST_PI_S]).astype(np.int64),
        n_backside=np.where(unbounded, 0, stats[:, 6 * n + K.ST_PI_B]).astype(np.int64),
        sections=sec,
        xs1_min=xs_min,
        xs1_max=xs_max,
        graze_distance=graze,
        grazing=periodic & (graze <= cfg.graze_tol),
        dsr_mesh=dsr_mesh,
        dir_mesh=dir_mesh,
        bdir_mesh=bdir_mesh,
        final_state=final,
        transient_periods=info[:, K.O_TRANSIENT].astype(np.int64),
        record_periods=info[:, K.O_RECORD].astype(np.int64),
        work=work,
        steps=(work * len(prep.grid.tau0)).astype(np.int64),
        steps_per_period=prep.steps_per_period,
    )
