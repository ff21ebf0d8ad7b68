"""Public batch entry points: `evaluate` (many cells, one parameter set) and `trajectory`."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields
from typing import Iterator, Literal

import numba
import numpy as np

from . import _kernel as K
from .mesh import StepGrid, mesh_tables, step_grid
from .errors import FieldError
from .params import Params
from .vocabulary import constraint_violation

DEFAULT_BOUND = 1.0e3  # |state| beyond which a cell is labelled unbounded
KNOWN_ORBITS = 16  # stable orbits a serial batch offers to its later cells
MAX_SECTIONS = K.MAX_SECTIONS  # Pi_s / Pi_b crossings kept per cell


@dataclass(frozen=True)
class Integration:
    """How cells are integrated and classified (every tolerance is justified in docs/model.md).

    method "shooting" (default): an adaptive transient of at least `n_transient` and at
    most `transient_budget` periods; whenever the last Poincare points repeat with some
    period p to within `shoot_tol`, Newton solves P^p(x) = x on the constraint subspace;
    a converged (residual <= `newton_tol`), stable orbit is the cell's attractor once the
    cell's distance to it has fallen by `verify_factor`. Without a periodic candidate a
    recorded window of `n_record` periods is tested for chaos (exponent) and for a closed
    invariant curve (quasi-periodic) first after `probe_start` periods, then every
    `probe_every` periods; whatever stays unresolved at the budget is undetermined, with
    the reason.

    method "fixed": brute force, exactly `n_transient` periods (shortened by `early_stop`
    when the points repeat to `early_stop_tol`), then one record classified by a strict
    repeat (`period_tol`) or by the same evidence as above.

    The step is at most T / `steps_per_period` and at most the fastest natural period
    divided by `steps_per_natural_period`, whatever omega is.
    """

    method: Literal["shooting", "fixed"] = "shooting"
    n_transient: int = 32
    transient_budget: int = 5000
    n_record: int = 64
    steps_per_period: int = 256
    steps_per_natural_period: int = 32
    check_every: int = 16
    shoot_tol: float = 1e-2
    newton_tol: float = 1e-10
    newton_iters: int = 12
    verify_factor: float = 0.1
    capture_radius: float = 0.05
    probe_start: int = 256
    probe_every: int = 512
    share_orbits: bool = True
    early_stop: bool = False
    early_stop_tol: float = 1e-8
    early_stop_min: int = 16
    period_tol: float = 1e-6
    max_period: int = 32
    chaos_tol: float = 0.01
    graze_tol: float = 1e-3
    event_location: bool = True
    bound: float = DEFAULT_BOUND
    # "constraint": stability and exponents in the whole physical state space (the
    # kinematic-constraint subspace); "symmetric": only within the invariant subspace of
    # planets moving alike (what a simulation that never breaks the planets' symmetry sees)
    subspace: Literal["constraint", "symmetric"] = "constraint"

    def __post_init__(self) -> None:
        def need(name: str, ok: bool, what: str) -> None:
            if not ok:
                raise FieldError(name, f"{what}, got {getattr(self, name)!r}")

        def integer(name: str) -> bool:
            v = getattr(self, name)
            return isinstance(v, (int, np.integer)) and not isinstance(v, bool)

        need("method", self.method in ("shooting", "fixed"), "must be 'shooting' or 'fixed'")
        for name, low in (("n_transient", 0), ("transient_budget", 1), ("n_record", 2), ("check_every", 1),
                          ("newton_iters", 1), ("probe_start", 0), ("probe_every", 1),
                          ("early_stop_min", 0), ("max_period", 1), ("steps_per_natural_period", 8)):
            need(name, integer(name) and getattr(self, name) >= low, f"must be an integer >= {low}")
        need("steps_per_period", integer("steps_per_period") and 8 <= self.steps_per_period <= 100000,
             "must be an integer in [8, 100000]")
        need("transient_budget", self.transient_budget >= self.n_transient or self.method == "fixed",
             "must be >= n_transient")
        for name in ("period_tol", "early_stop_tol", "shoot_tol", "newton_tol", "capture_radius", "bound", "graze_tol",
                     "verify_factor"):
            v = getattr(self, name)
            need(name, isinstance(v, (int, float)) and math.isfinite(v) and v > 0, "must be a finite number > 0")
        need("chaos_tol", math.isfinite(self.chaos_tol) and self.chaos_tol >= 0, "must be >= 0")
        need("verify_factor", self.verify_factor < 1, "must be < 1")
        need("subspace", self.subspace in ("constraint", "symmetric"), "must be 'constraint' or 'symmetric'")

    @property
    def largest_period(self) -> int:
        return min(self.max_period, self.n_record // 2)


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

    def __getitem__(self, key: str) -> np.ndarray:
        return getattr(self, key)

    def keys(self) -> list[str]:
        return [f.name for f in fields(self)]

    def __iter__(self) -> Iterator[str]:
        return iter(self.keys())

    def __len__(self) -> int:
        return len(self.period)


def _model_vector(p: Params, bound: float, linear: bool = False) -> np.ndarray:
    """The kernel's scalar parameters; `linear` zeroes loads, excitation and backlash
    offsets, which turns the right-hand side into its tangent map A(t, regime) v."""
    m = np.zeros(K.N_MODEL)
    m[K.P_N] = p.n_planets
    m[K.P_OS], m[K.P_OP], m[K.P_OC] = p.o_s, p.o_p, p.o_c
    m[K.P_ZS], m[K.P_ZR] = p.zeta_s, p.zeta_r
    m[K.P_T] = 2.0 * np.pi / p.omega
    m[K.P_MUS], m[K.P_MUR] = p.mu_s, p.mu_r
    m[K.P_BOUND] = bound
    if not linear:
        m[K.P_F1], m[K.P_F2] = p.F1, p.F2
        m[K.P_A1], m[K.P_A2] = p.eps1 * p.omega**2, p.eps2 * p.omega**2
        m[K.P_D1], m[K.P_D2] = p.D1, p.D2
    return m


@functools.lru_cache(maxsize=256)
def fastest_natural_frequency(p: Params) -> float:
    """Largest |eigenvalue| of the linearised first-order system with every mesh in
    contact, over one mesh period (stiffness, friction terms and damping as tabulated).
    Its inverse sets the time scale the RK4 step must resolve at any omega."""
    tables = mesh_tables(p)
    n = p.n_planets
    offsets = np.concatenate([tables.sun_phases, tables.ring_phases])
    tau = np.linspace(0.0, 1.0, 257)[:-1]
    phase = np.mod(tau[:, None] + offsets[None, :], 1.0)
    ks = np.stack([tables.evaluate(0, 0, phase[:, i]) for i in range(n)], axis=1)
    kr = np.stack([tables.evaluate(1, 0, phase[:, n + i]) for i in range(n)], axis=1)
    hs, hps, h2s = (1 + p.mu_s * np.stack([tables.evaluate(0, f, phase[:, i]) for i in range(n)], axis=1) for f in (1, 2, 3))
    hr, hpr = (1 + p.mu_r * np.stack([tables.evaluate(1, f, phase[:, n + i]) for i in range(n)], axis=1) for f in (1, 2))
    fastest = 0.0
    eye = np.eye(n)
    for t in range(len(tau)):
        def coupling(ws: np.ndarray, wr: np.ndarray) -> np.ndarray:
            a = np.empty((2 * n, 2 * n))
            a[:n, :n] = p.o_s * hs[t] * ws + p.o_p * eye * (hps[t] * ws)
            a[:n, n:] = p.o_c * hr[t] * wr - p.o_p * eye * (hpr[t] * wr)
            a[n:, :n] = p.o_c * h2s[t] * ws - p.o_p * eye * (hps[t] * ws)
            a[n:, n:] = p.o_c * hr[t] * wr + p.o_p * eye * (hpr[t] * wr)
            return a
        stiff = coupling(ks[t], kr[t])
        damp = coupling(np.full(n, p.zeta_s), np.full(n, p.zeta_r))
        first = np.block([[np.zeros((2 * n, 2 * n)), np.eye(2 * n)], [-stiff, -damp]])
        fastest = max(fastest, float(np.abs(np.linalg.eigvals(first)).max()))
    return fastest


def effective_steps_per_period(p: Params, cfg: Integration) -> int:
    """max(steps_per_period, T / h_max) with h_max = (2 pi / omega_max) / steps_per_natural_period."""
    # omega, excitation and loads do not enter the linearisation: one cache entry per scan
    fastest = fastest_natural_frequency(p.replace(omega=1.0, eps1=0.0, eps2=0.0, F1=0.0, F2=0.0))
    h_max = 2.0 * np.pi / fastest / cfg.steps_per_natural_period
    period = 2.0 * np.pi / p.omega
    return max(cfg.steps_per_period, int(math.ceil(period / h_max - 1e-9)))


@functools.lru_cache(maxsize=16)
def constraint_basis(n: int) -> np.ndarray:
    """Orthonormal rows spanning {y : x_s,i + x_r,i = x_s,j + x_r,j and the same for the
    velocities}: 2N + 2 directions; the 2(N - 1) neutral ones are left out."""
    rows = []
    for off in (0, n):
        for i in range(1, n):
            c = np.zeros(4 * n)
            c[off + i] = c[2 * n + off + i] = 1.0
            c[off] = c[2 * n + off] = -1.0
            rows.append(c)
    if not rows:
        return np.eye(4 * n)
    _, s, vt = np.linalg.svd(np.array(rows))
    rank = int((s > 1e-12).sum())
    basis = np.ascontiguousarray(vt[rank:])
    basis.setflags(write=False)
    return basis


@functools.lru_cache(maxsize=16)
def symmetric_basis(n: int) -> np.ndarray:
    """Orthonormal rows spanning the states with every planet alike: 4 directions (x_s, x_s',
    x_r, x_r' of all planets together), inside the constraint subspace."""
    basis = np.zeros((4, 4 * n))
    for block in range(4):
        basis[block, block * n:(block + 1) * n] = 1.0 / math.sqrt(n)
    basis.setflags(write=False)
    return basis


def state_basis(params: Params, cfg: Integration, y0: np.ndarray | None = None) -> np.ndarray:
    """The subspace Newton, the multipliers and the Lyapunov exponent work in. The
    symmetric one is invariant only when the planets' meshes are in phase and the states
    have every planet alike; anything else is refused (field `subspace`)."""
    n = params.n_planets
    if cfg.subspace == "constraint":
        return constraint_basis(n)
    tables = mesh_tables(params)
    if np.ptp(tables.sun_phases) > 1e-12 or np.ptp(tables.ring_phases) > 1e-12:
        raise FieldError("subspace", "'symmetric' needs the planets' meshes in phase (sun and ring mesh phases "
                         "equal for every planet)")
    if y0 is not None:
        blocks = np.asarray(y0, dtype=float).reshape(len(y0), 4, n)
        if np.abs(blocks - blocks[:, :, :1]).max(initial=0.0) > 1e-12 * max(1.0, np.abs(blocks).max(initial=0.0)):
            raise FieldError("subspace", "'symmetric' needs every planet alike in the initial states (planets: all)")
    return symmetric_basis(n)


@dataclass(frozen=True)
class _Prepared:
    model: np.ndarray
    model_lin: np.ndarray
    grid: StepGrid
    g: tuple
    steps_per_period: int


def _prepare(p: Params, cfg: Integration) -> _Prepared:
    tables = mesh_tables(p)
    spp = effective_steps_per_period(p, cfg)
    grid = step_grid(tables, spp)
    model = _model_vector(p, cfg.bound)
    offsets = np.concatenate([tables.sun_phases, tables.ring_phases])
    table = K.coefficient_table(
        p.n_planets, grid.tau0, grid.dtau, grid.piece, grid.wrap, tables.breaks, tables.coeffs, offsets, model, 7 * p.n_planets + 1
    )
    g = (grid.tau0, grid.dtau, grid.piece, grid.wrap, table, tables.breaks, tables.coeffs, offsets)
    return _Prepared(model, _model_vector(p, cfg.bound, linear=True), grid, g, spp)


def _settings(cfg: Integration) -> tuple[np.ndarray, np.ndarray]:
    icfg = np.zeros(K.N_ICFG, dtype=np.int64)
    icfg[K.I_METHOD] = K.METHOD_SHOOTING if cfg.method == "shooting" else K.METHOD_FIXED
    icfg[K.I_N_MIN] = cfg.n_transient
    icfg[K.I_BUDGET] = cfg.transient_budget
    icfg[K.I_N_RECORD] = cfg.n_record
    icfg[K.I_CHECK_EVERY] = cfg.check_every
    icfg[K.I_N_MAX] = cfg.largest_period
    icfg[K.I_NEWTON_ITERS] = cfg.newton_iters
    icfg[K.I_PROBE_START] = cfg.probe_start
    icfg[K.I_PROBE_EVERY] = cfg.probe_every
    icfg[K.I_LOCATE] = int(cfg.event_location)
    icfg[K.I_EARLY_STOP] = int(cfg.early_stop)
    icfg[K.I_ES_MIN] = cfg.early_stop_min
    fcfg = np.zeros(K.N_FCFG)
    fcfg[K.F_PERIOD_TOL] = cfg.period_tol
    fcfg[K.F_SHOOT_TOL] = cfg.shoot_tol
    fcfg[K.F_NEWTON_TOL] = cfg.newton_tol
    fcfg[K.F_CAPTURE] = cfg.capture_radius
    fcfg[K.F_CHAOS_TOL] = cfg.chaos_tol
    fcfg[K.F_ES_TOL] = cfg.early_stop_tol
    fcfg[K.F_GRAZE_TOL] = cfg.graze_tol
    fcfg[K.F_VERIFY_FACTOR] = cfg.verify_factor
    return icfg, fcfg


def check_states(p: Params, y0: np.ndarray, *, atol: float = 1e-9) -> np.ndarray:
    """Validate initial states: shape (cells, 4N), finite, and on the kinematic constraint
    x_s,i + x_r,i = x_s,j + x_r,j (same for velocities) that Eq. (18) conserves."""
    y0 = np.ascontiguousarray(np.asarray(y0, dtype=np.float64))
    n = p.n_planets
    if y0.ndim == 1:
        y0 = y0[None, :]
    if y0.ndim != 2 or y0.shape[1] != 4 * n:
        raise FieldError("y0", f"expected shape (cells, {4 * n}), got {y0.shape}")
    if not np.isfinite(y0).all():
        raise FieldError("y0", "contains NaN or infinite values")
    bad = constraint_violation(y0, n, atol)
    if bad.size:
        raise FieldError(
            "y0", f"cell {bad[0]} violates the kinematic constraint x_s,i + x_r,i = x_s,j + x_r,j "
            "(and for velocities); such states never converge (docs/model.md). "
            "Build states with pgtcore.initial_states."
        )
    return y0


def initial_states(
    p: Params,
    x_s: np.ndarray,
    v_s: np.ndarray,
    x_r: float = 0.0,
    v_r: float = 0.0,
    planets: Literal["all", "first"] = "all",
    x_s_others: float = 0.0,
    v_s_others: float = 0.0,
) -> np.ndarray:
    """Initial states (cells, 4N) from planet-1 coordinates (x_s, v_s).

    'all' gives every planet the same (x_s, v_s, x_r, v_r) (Sect. 4.2's Omega). 'first'
    perturbs planet 1 physically: the other planets sit at (x_s_others, v_s_others, x_r, v_r)
    and planet 1's ring coordinates move opposite to its sun coordinates, so
    x_s1 + x_r1 = x_s_others + x_r holds.
    """
    x_s = np.atleast_1d(np.asarray(x_s, dtype=float))
    v_s = np.atleast_1d(np.asarray(v_s, dtype=float))
    x_s, v_s = np.broadcast_arrays(x_s, v_s)
    n = p.n_planets
    y = np.empty((x_s.size, 4 * n))
    if planets == "all":
        y[:, :n] = x_s.reshape(-1, 1)
        y[:, n : 2 * n] = v_s.reshape(-1, 1)
        y[:, 2 * n : 3 * n] = x_r
        y[:, 3 * n :] = v_r
    elif planets == "first":
        y[:, :n] = x_s_others
        y[:, n : 2 * n] = v_s_others
        y[:, 2 * n : 3 * n] = x_r
        y[:, 3 * n :] = v_r
        y[:, 0] = x_s.ravel()
        y[:, n] = v_s.ravel()
        y[:, 2 * n] = x_r + x_s_others - x_s.ravel()
        y[:, 3 * n] = v_r + v_s_others - v_s.ravel()
    else:
        raise FieldError("planets", f"must be 'all' or 'first', got {planets!r}")
    return y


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
    **settings: object,
) -> Evaluation:
    """Integrate, resolve and classify a batch of cells (rows of `y0`) at one parameter set.

    Keyword settings are fields of `Integration` (method, n_transient, transient_budget,
    n_record, steps_per_period, tolerances, ...). `parallel`: cells run on Numba's threads
    (`threads` of them, GIL released); with `parallel=False` they run serially on the
    calling thread, which is what a Dask worker thread wants, and stable orbits found by
    earlier cells are offered to later ones (`share_orbits`).

    `settle` applies the staged chaos verdict (see `settle_batch`) to the batch; evaluating a
    block in slices, call each slice with `settle=False` and the same `known_orbits`, then
    `settle_batch` once on the concatenated result: the same as one call on the whole block.
    """
    cfg = Integration(**settings)  # type: ignore[arg-type]
    y0 = check_states(params, y0)
    prep = _prepare(params, cfg)
    icfg, fcfg = _settings(cfg)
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
    previous = numba.get_num_threads()
    if threads is not None and parallel:
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))

    def run(rows: np.ndarray, start: np.ndarray, icfg_run: np.ndarray) -> None:
        out = [a[rows] for a in (poincare, stats, sec, mult, final, info)]
        if parallel:
            K.integrate_batch(n, start, icfg_run, fcfg, basis, prep.g, prep.model, prep.model_lin, *out)
        else:
            K.integrate_batch_serial(n, start, icfg_run, fcfg, basis, prep.g, prep.model, prep.model_lin, known_pts,
                                     known_p, known_n, *out)
        for a, b in zip((poincare, stats, sec, mult, final, info), out):
            a[rows] = b

    try:
        run(np.arange(cells), y0, icfg)
    finally:
        numba.set_num_threads(previous)
    if d < 2 * n + 2:  # the symmetric subspace: its 4 multipliers, the rest unknown
        mult = np.concatenate([mult, np.full((cells, 2 * n + 2 - d, 2), np.nan)], axis=1)
    ev = _assemble(n, cfg, prep, poincare, stats, sec, mult, final, info)
    if settle and cfg.method == "shooting":
        ev = settle_batch(params, ev, known_orbits=known_orbits, parallel=parallel, threads=threads, **settings)
    return ev


def settle_batch(params: Params, ev: Evaluation, *, known_orbits: KnownOrbits | None = None, parallel: bool = False,
                 threads: int | None = None, **settings: object) -> Evaluation:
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
    cell captured before it never wandered long enough to be judged chaotic."""
    from .survival import settle_verdicts

    cfg = Integration(**settings)  # type: ignore[arg-type]
    if cfg.method != "shooting":
        return ev
    fields_ = {name: (ev[name].copy() if isinstance(ev[name], np.ndarray) else ev[name]) for name in ev.keys()}

    def advance(rows: np.ndarray, now: int, target: int) -> None:
        # the stage's record ends at the target: probe once, as late as the record allows
        more = dict(settings, n_transient=0, probe_start=max(0, target - now - cfg.n_record),
                    transient_budget=max(1, target - now))
        r = evaluate(params, fields_["final_state"][rows], known_orbits=known_orbits, parallel=parallel,
                     threads=threads, settle=False, **more)
        before = {name: fields_[name][rows].copy() for name in ("transient_periods", "work", "steps")}
        for name, value in fields_.items():
            if isinstance(value, np.ndarray):
                value[rows] = r[name]
        for name, value in before.items():
            fields_[name][rows] += value

    settle_verdicts(fields_["motion"], fields_["reason"], fields_["period"], fields_["transient_periods"],
                    cfg.transient_budget, float(min(cfg.probe_start, cfg.transient_budget)), advance)
    return Evaluation(**fields_)


def _assemble(n, cfg, prep, poincare, stats, sec, mult, final, info) -> Evaluation:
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
    xs_min = np.where(unbounded, np.nan, stats[:, 6 * n])
    xs_max = np.where(unbounded, np.nan, stats[:, 6 * n + 1])
    graze = np.where(unbounded, np.nan, stats[:, 6 * n + 4])
    dsr_mesh = share[:, :, K.DRIVE]
    bdir_mesh = share[:, :, K.BACK]
    dir_mesh = share[:, :, K.GAP] + bdir_mesh
    written = np.minimum(stats[:, 6 * n + 5], K.MAX_SECTIONS).astype(np.int64)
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
        n_separation=np.where(unbounded, 0, stats[:, 6 * n + 2]).astype(np.int64),
        n_backside=np.where(unbounded, 0, stats[:, 6 * n + 3]).astype(np.int64),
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


@dataclass(frozen=True)
class Trajectory:
    t: np.ndarray  # (samples,) dimensionless time, step ends and located events
    y: np.ndarray  # (samples, 4N)
    poincare: np.ndarray  # (n_periods, 4N) states at t = k T over the dense window
    period: int
    motion: int
    lyapunov: float
    evaluation: Evaluation  # the cell's full classification

    def __getitem__(self, key: str) -> object:
        return getattr(self, key)


def _one_cell(params: Params, y: np.ndarray, field: str, n_periods: object, low: int, high: int) -> np.ndarray:
    """One checked state (1, 4N) and a period count in [low, high], or a FieldError naming
    what is wrong: the shared guard of the single-cell entry points."""
    y = check_states(params, y)
    if y.shape[0] != 1:
        raise FieldError(field, f"one state, got {y.shape[0]}")
    if not (isinstance(n_periods, (int, np.integer)) and not isinstance(n_periods, bool)
            and low <= n_periods <= high):
        raise FieldError("n_periods", f"must be an integer in [{low}, {high}], got {n_periods!r}")
    return y


def dense_series(params: Params, state: np.ndarray, n_periods: int, *, t0: float = 0.0,
                 **settings: object) -> tuple[np.ndarray, np.ndarray]:
    """Dense samples (t, y) over `n_periods` from `state` at time `t0` (step ends and located
    contact switches), without classifying anything: drawing a stored cell's attractor
    from its stored final state."""
    state = _one_cell(params, state, "state", n_periods, 1, 4096)
    cfg = Integration(**settings)  # type: ignore[arg-type]
    prep = _prepare(params, cfg)
    n = params.n_planets
    capacity = int(n_periods) * (len(prep.grid.tau0) + 4 * K.MAX_EVENTS_PER_STEP) + 1
    dense = np.empty((capacity, 4 * n + 1))
    count = K.dense_periods(n, state[0], int(n_periods), prep.g, prep.model, prep.model_lin, cfg.event_location,
                            cfg.bound, dense, float(t0))
    return dense[:count, 0].copy(), dense[:count, 1:].copy()


def stroboscopic(params: Params, y0: np.ndarray, n_periods: int, **settings: object) -> np.ndarray:
    """The states at t = k T, k = 1..n_periods, from one initial state: the transient replayed
    as `evaluate` integrated it (the same steps and contact switches; the trajectory never
    depends on the tangents, records or Newton solves beside it). Replaying a shooting cell's
    `transient_periods` from its initial state ends on its `final_state` (non-periodic cells)
    or next to its orbit (periodic cells). Rows after a divergence are NaN."""
    y0 = _one_cell(params, y0, "y0", n_periods, 0, 1_000_000)
    cfg = Integration(**settings)  # type: ignore[arg-type]
    prep = _prepare(params, cfg)
    out = np.full((int(n_periods), y0.shape[1]), np.nan)
    if n_periods:
        K.poincare_periods(params.n_planets, y0[0], int(n_periods), prep.g, prep.model, prep.model_lin,
                           cfg.event_location, cfg.bound, out)
    return out


def trajectory(params: Params, y0: np.ndarray, *, n_periods: int = 16, **settings: object) -> Trajectory:
    """Dense time series of one cell over `n_periods` on its attractor (after the cell was
    classified like `evaluate` does): phase portraits and time histories."""
    y0 = _one_cell(params, y0, "y0", n_periods, 1, 4096)
    ev = evaluate(params, y0, parallel=False, **settings)
    n = params.n_planets
    start = ev.final_state[0]
    T = 2.0 * np.pi / params.omega
    if not np.isfinite(start).all():
        empty = np.empty((0, 4 * n))
        return Trajectory(np.empty(0), empty, empty, 0, int(ev.motion[0]), float("nan"), ev)
    t0 = float(ev.transient_periods[0]) * T
    t, y = dense_series(params, start[None, :], n_periods, t0=t0, **settings)
    marks = t0 + T * np.arange(1, n_periods + 1)
    idx = np.clip(np.searchsorted(t, marks - 1e-9 * T), 0, len(t) - 1)
    return Trajectory(t=t, y=y, poincare=y[idx], period=int(ev.period[0]), motion=int(ev.motion[0]),
                      lyapunov=float(ev.lyapunov[0]), evaluation=ev)
