"""Public batch entry points: `evaluate` (many cells, one parameter set) and `trajectory`."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Iterator, Literal

import numba
import numpy as np

from . import _kernel as K
from .mesh import StepGrid, mesh_tables, step_grid
from .params import Params

DEFAULT_BOUND = 1.0e3  # |state| beyond which a cell is labelled unbounded


@dataclass(frozen=True)
class Integration:
    """How cells are integrated and classified (tolerances documented in docs/model.md)."""

    n_transient: int = 300
    n_record: int = 64
    steps_per_period: int = 256
    early_stop: bool = True
    event_location: bool = True
    period_tol: float = 1e-6  # Poincare repeat tolerance, relative to max(1, |P|)
    early_stop_tol: float = 1e-8  # repeat tolerance that ends the transient early
    early_stop_min: int = 16  # periods before the early-stop test starts
    max_period: int = 32
    chaos_tol: float = 0.01  # chaotic if lambda * T > chaos_tol
    lyapunov_d0: float = 1e-8
    bound: float = DEFAULT_BOUND

    def __post_init__(self) -> None:
        def need(name: str, ok: bool, what: str) -> None:
            if not ok:
                raise ValueError(f"{name}: {what}, got {getattr(self, name)!r}")

        need("n_transient", isinstance(self.n_transient, (int, np.integer)) and self.n_transient >= 0, "must be an integer >= 0")
        need("n_record", isinstance(self.n_record, (int, np.integer)) and self.n_record >= 2, "must be an integer >= 2")
        need("steps_per_period", isinstance(self.steps_per_period, (int, np.integer)) and 8 <= self.steps_per_period <= 100000, "must be an integer in [8, 100000]")
        need("max_period", isinstance(self.max_period, (int, np.integer)) and self.max_period >= 1, "must be an integer >= 1")
        for name in ("period_tol", "early_stop_tol", "lyapunov_d0", "bound"):
            need(name, np.isfinite(getattr(self, name)) and getattr(self, name) > 0, "must be > 0")
        need("chaos_tol", np.isfinite(self.chaos_tol) and self.chaos_tol >= 0, "must be >= 0")


@dataclass(frozen=True)
class Evaluation:
    """Per-cell results of `evaluate`; also readable as a mapping (`result["dsr"]`).

    Mesh index m: 0..N-1 sun-planet meshes s1..sN, N..2N-1 planet-ring meshes r1..rN.
    """

    poincare: np.ndarray  # (cells, n_record, 4N) states at t = k T (Eq. 38)
    period: np.ndarray  # (cells,) int, n of a period-n response, 0 otherwise
    motion: np.ndarray  # (cells,) int8, pgtcore.Motion codes
    lyapunov: np.ndarray  # (cells,) largest Lyapunov exponent per unit dimensionless time
    dsr: np.ndarray  # (cells,) Eq. (45) for mesh s1
    dir: np.ndarray  # (cells,) Eq. (42) for mesh s1
    bdir: np.ndarray  # (cells,) Eq. (46) for mesh s1
    separation: np.ndarray  # (cells,) bool: time spent with |x_s1| < D1 (Pi_s crossed)
    backside: np.ndarray  # (cells,) bool: time spent with x_s1 <= -D1 (Pi_b crossed)
    n_separation: np.ndarray  # (cells,) crossings of Pi_s (x_s1 = D1) in the recorded window
    n_backside: np.ndarray  # (cells,) crossings of Pi_b (x_s1 = -D1)
    xs1_min: np.ndarray  # (cells,)
    xs1_max: np.ndarray  # (cells,)
    dsr_mesh: np.ndarray  # (cells, 2N) DSR of every mesh
    dir_mesh: np.ndarray  # (cells, 2N)
    bdir_mesh: np.ndarray  # (cells, 2N)
    transient_periods: np.ndarray  # (cells,) transient periods actually integrated

    def __getitem__(self, key: str) -> np.ndarray:
        return getattr(self, key)

    def keys(self) -> list[str]:
        return [f.name for f in fields(self)]

    def __iter__(self) -> Iterator[str]:
        return iter(self.keys())

    def __len__(self) -> int:
        return len(self.period)


def _model_vector(p: Params, bound: float) -> np.ndarray:
    m = np.zeros(K.N_MODEL)
    m[K.P_N] = p.n_planets
    m[K.P_OS], m[K.P_OP], m[K.P_OC] = p.o_s, p.o_p, p.o_c
    m[K.P_F1], m[K.P_F2] = p.F1, p.F2
    m[K.P_A1], m[K.P_A2] = p.eps1 * p.omega**2, p.eps2 * p.omega**2
    m[K.P_D1], m[K.P_D2] = p.D1, p.D2
    m[K.P_ZS], m[K.P_ZR] = p.zeta_s, p.zeta_r
    m[K.P_T] = 2.0 * np.pi / p.omega
    m[K.P_MUS], m[K.P_MUR] = p.mu_s, p.mu_r
    m[K.P_BOUND] = bound
    return m


@dataclass(frozen=True)
class _Prepared:
    model: np.ndarray
    grid: StepGrid
    table: np.ndarray
    breaks: np.ndarray
    coeffs: np.ndarray
    offsets: np.ndarray


def _prepare(p: Params, steps_per_period: int, bound: float) -> _Prepared:
    tables = mesh_tables(p)
    grid = step_grid(tables, steps_per_period)
    model = _model_vector(p, bound)
    offsets = np.concatenate([tables.sun_phases, tables.ring_phases])
    table = K.coefficient_table(
        p.n_planets, grid.tau0, grid.dtau, grid.piece, grid.wrap, tables.breaks, tables.coeffs, offsets, model, 7 * p.n_planets + 1
    )
    return _Prepared(model, grid, table, tables.breaks, tables.coeffs, offsets)


def check_states(p: Params, y0: np.ndarray, *, atol: float = 1e-9) -> np.ndarray:
    """Validate initial states: shape (cells, 4N), finite, and on the kinematic constraint
    x_s,i + x_r,i = x_s,j + x_r,j (same for velocities) that Eq. (18) conserves."""
    y0 = np.ascontiguousarray(np.asarray(y0, dtype=np.float64))
    n = p.n_planets
    if y0.ndim == 1:
        y0 = y0[None, :]
    if y0.ndim != 2 or y0.shape[1] != 4 * n:
        raise ValueError(f"y0: expected shape (cells, {4 * n}), got {y0.shape}")
    if not np.isfinite(y0).all():
        raise ValueError("y0: contains NaN or infinite values")
    sums_x = y0[:, :n] + y0[:, 2 * n : 3 * n]
    sums_v = y0[:, n : 2 * n] + y0[:, 3 * n :]
    scale = 1.0 + np.abs(y0).max(axis=1)
    spread = np.maximum(np.ptp(sums_x, axis=1), np.ptp(sums_v, axis=1))
    bad = np.flatnonzero(spread > atol * scale)
    if bad.size:
        raise ValueError(
            f"y0: cell {bad[0]} violates the kinematic constraint x_s,i + x_r,i = x_s,j + x_r,j "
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
        raise ValueError(f"planets: must be 'all' or 'first', got {planets!r}")
    return y


def evaluate(
    params: Params,
    y0: np.ndarray,
    *,
    n_transient: int = 300,
    n_record: int = 64,
    steps_per_period: int = 256,
    early_stop: bool = True,
    threads: int | None = None,
    parallel: bool = True,
    **settings: object,
) -> Evaluation:
    """Integrate and analyse a batch of cells (rows of `y0`) at one parameter set.

    `parallel`: cells run on Numba's threads (`threads` of them, GIL released); with
    `parallel=False` they run serially on the calling thread, which is what a Dask worker
    thread wants. Extra keyword settings are fields of `Integration` (tolerances,
    event_location, bound, ...).
    """
    cfg = Integration(n_transient=n_transient, n_record=n_record, steps_per_period=steps_per_period,
                      early_stop=early_stop, **settings)  # type: ignore[arg-type]
    y0 = check_states(params, y0)
    prep = _prepare(params, cfg.steps_per_period, cfg.bound)
    n = params.n_planets
    cells = y0.shape[0]
    nd = 4 * n
    poincare = np.empty((cells, cfg.n_record, nd))
    stats = np.zeros((cells, 6 * n + 4))
    period = np.zeros(cells, dtype=np.int64)
    motion = np.zeros(cells, dtype=np.int8)
    lyapunov = np.zeros(cells)
    transient = np.zeros(cells, dtype=np.int64)
    n_max = min(cfg.max_period, cfg.n_record // 2)
    previous = numba.get_num_threads()
    batch = K.integrate_batch if parallel else K.integrate_batch_serial
    if threads is not None and parallel:
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    try:
        g = prep.grid
        batch(
            n, y0, cfg.n_transient, cfg.n_record, cfg.early_stop, cfg.early_stop_tol, cfg.early_stop_min,
            cfg.period_tol, n_max, cfg.chaos_tol, cfg.lyapunov_d0, g.tau0, g.dtau, g.piece, g.wrap,
            prep.table, prep.breaks, prep.coeffs, prep.offsets, prep.model, cfg.event_location,
            poincare, stats, period, motion, lyapunov, transient,
        )
    finally:
        numba.set_num_threads(previous)
    return _assemble(n, poincare, stats, period, motion, lyapunov, transient)


def _assemble(n, poincare, stats, period, motion, lyapunov, transient) -> Evaluation:
    times = stats[:, : 6 * n].reshape(len(period), 2 * n, 3)
    total = times.sum(axis=2)
    unbounded = motion == K.M_UNBOUNDED
    with np.errstate(invalid="ignore", divide="ignore"):
        share = times / total[:, :, None]
    share[unbounded] = np.nan
    xs_min = np.where(unbounded, np.nan, stats[:, 6 * n])
    xs_max = np.where(unbounded, np.nan, stats[:, 6 * n + 1])
    dsr_mesh = share[:, :, K.DRIVE]
    bdir_mesh = share[:, :, K.BACK]
    dir_mesh = share[:, :, K.GAP] + bdir_mesh
    return Evaluation(
        poincare=poincare,
        period=period,
        motion=motion,
        lyapunov=lyapunov,
        dsr=dsr_mesh[:, 0].copy(),
        dir=dir_mesh[:, 0].copy(),
        bdir=bdir_mesh[:, 0].copy(),
        separation=(times[:, 0, K.GAP] > 0) & ~unbounded,
        backside=(times[:, 0, K.BACK] > 0) & ~unbounded,
        n_separation=np.where(unbounded, 0, stats[:, 6 * n + 2]).astype(np.int64),
        n_backside=np.where(unbounded, 0, stats[:, 6 * n + 3]).astype(np.int64),
        xs1_min=xs_min,
        xs1_max=xs_max,
        dsr_mesh=dsr_mesh,
        dir_mesh=dir_mesh,
        bdir_mesh=bdir_mesh,
        transient_periods=transient,
    )


@dataclass(frozen=True)
class Trajectory:
    t: np.ndarray  # (samples,) dimensionless time, step ends and located events
    y: np.ndarray  # (samples, 4N)
    poincare: np.ndarray  # (n_periods, 4N)
    period: int
    motion: int
    lyapunov: float

    def __getitem__(self, key: str) -> object:
        return getattr(self, key)


def trajectory(
    params: Params,
    y0: np.ndarray,
    *,
    n_transient: int = 300,
    n_periods: int = 16,
    steps_per_period: int = 256,
    early_stop: bool = True,
    **settings: object,
) -> Trajectory:
    """Dense time series of one cell over `n_periods` after the transient (phase portraits)."""
    cfg = Integration(n_transient=n_transient, n_record=max(2, n_periods), steps_per_period=steps_per_period,
                      early_stop=early_stop, **settings)  # type: ignore[arg-type]
    y0 = check_states(params, y0)
    if y0.shape[0] != 1:
        raise ValueError(f"y0: trajectory takes one state, got {y0.shape[0]}")
    prep = _prepare(params, cfg.steps_per_period, cfg.bound)
    n = params.n_planets
    g = prep.grid
    capacity = cfg.n_record * (len(g.tau0) + 4 * K.MAX_EVENTS_PER_STEP) + 1
    dense = np.empty((capacity, 4 * n + 1))
    poincare = np.empty((cfg.n_record, 4 * n))
    stats = np.zeros(6 * n + 4)
    per, mot, lyap, _, count = K.integrate_cell(
        n, y0[0], cfg.n_transient, cfg.n_record, cfg.early_stop, cfg.early_stop_tol, cfg.early_stop_min,
        cfg.period_tol, min(cfg.max_period, cfg.n_record // 2), cfg.chaos_tol, cfg.lyapunov_d0,
        g.tau0, g.dtau, g.piece, g.wrap, prep.table, prep.breaks, prep.coeffs, prep.offsets, prep.model,
        cfg.event_location, poincare, stats, dense,
    )
    return Trajectory(t=dense[:count, 0].copy(), y=dense[:count, 1:].copy(), poincare=poincare,
                      period=int(per), motion=int(mot), lyapunov=float(lyap))
