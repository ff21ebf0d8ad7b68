"""How cells are integrated: the `Integration` settings, the step size every omega needs,
and `prepare`, which turns parameters and settings into what the kernels take."""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from typing import Literal

import numpy as np

from . import _kernel as K
from .errors import FieldError
from .mesh import StepGrid, mesh_tables, step_grid
from .params import Params

DEFAULT_BOUND = 1.0e3  # |state| beyond which a cell is labelled unbounded
KERNELS = ("lockstep", "scalar")
# the process-wide default kernel: lockstep, the faster (bench/kernel.py section 4, docs/performance.md);
# PGT_KERNEL=scalar switches every call to the reference kernel (campaign workers inherit it),
# the `kernel` setting one call or spec
DEFAULT_KERNEL = os.environ.get("PGT_KERNEL", "lockstep")
LANE_WIDTHS = K.lockstep.WIDTHS  # the lockstep widths compiled
DEFAULT_LANES = K.lockstep.WIDTH  # lockstep cells per group: bench/kernel.py section 4 measures it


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

    kernel "lockstep" (default, PGT_KERNEL changes it): `lanes` cells advanced together in
    SIMD lockstep (pgtcore/_kernel/lockstep.py; docs/kernel.md), bit for bit the scalar
    kernel's results with `share_orbits` off, which it implies (its cells are independent);
    a call of too few cells to fill a third of the lanes runs the scalar kernel without
    sharing, which is what the lanes would run (`_kernel.runs_in_lanes`); "scalar": one cell at a time, the reference, the only one that shares orbits between
    cells. Without event location the scalar kernel runs.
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
    kernel: Literal["lockstep", "scalar"] = DEFAULT_KERNEL  # type: ignore[assignment]
    lanes: int = DEFAULT_LANES
    # cells per parameter value followed on past their predictability horizon on a chaotic set
    # (settle_batch; the rest stop there: their fate is the set's exit distribution); 0
    # follows every one to its escape or the budget (the cost of a brute force)
    fate_samples: int = 64
    # periods a cell still undetermined at transient_budget for a reason other than chaos
    # (contracting, inconclusive, only unstable orbits found) goes on to: a slow approach to a
    # stable orbit, which a longer run settles (settle_batch)
    resolve_budget: int = 20000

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
                          ("early_stop_min", 0), ("max_period", 1), ("steps_per_natural_period", 8),
                          ("fate_samples", 0), ("resolve_budget", 1)):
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
        need("kernel", self.kernel in KERNELS, "must be 'lockstep' or 'scalar'")
        need("lanes", integer("lanes") and self.lanes in LANE_WIDTHS, f"must be one of {', '.join(map(str, LANE_WIDTHS))}")

    @property
    def largest_period(self) -> int:
        return min(self.max_period, self.n_record // 2)

    @property
    def lockstep(self) -> bool:
        """Whether cells run in SIMD lockstep (it needs located events)."""
        return self.kernel == "lockstep" and self.event_location


def model_vector(p: Params, bound: float, linear: bool = False) -> np.ndarray:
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


@dataclass(frozen=True)
class Prepared:
    """What the kernels need of one parameter set under one integration: the model vectors
    (and the tangent one), the switching-aligned step grid and its coefficient tables."""


    model: np.ndarray
    model_lin: np.ndarray
    grid: StepGrid
    g: tuple
    steps_per_period: int


def prepare(p: Params, cfg: Integration) -> Prepared:
    tables = mesh_tables(p)
    spp = effective_steps_per_period(p, cfg)
    grid = step_grid(tables, spp)
    model = model_vector(p, cfg.bound)
    offsets = np.concatenate([tables.sun_phases, tables.ring_phases])
    table = K.coefficient_table(
        p.n_planets, grid.tau0, grid.dtau, grid.piece, grid.wrap, tables.breaks, tables.coeffs, offsets, model,
        K.n_coefficients(p.n_planets))
    g = (grid.tau0, grid.dtau, grid.piece, grid.wrap, table, tables.breaks, tables.coeffs, offsets)
    return Prepared(model, model_vector(p, cfg.bound, linear=True), grid, g, spp)


def kernel_settings(cfg: Integration, torus_look: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The integer and float settings vectors of the kernels (layout in pgtcore/_kernel/layout.py).
    `torus_look`: a shooting cell that found only unstable orbits ends at a probe whose record
    is recurrent, for the caller's torus test (pgtcore.evaluate)."""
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
    icfg[K.I_TORUS_LOOK] = int(torus_look)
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
