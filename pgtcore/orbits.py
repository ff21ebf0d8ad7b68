"""Periodic orbits of the period map: shooting (Newton on the constraint subspace) and the
monodromy matrix from the variational equations with saltation at contact switches."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _kernel as K
from .integration import Integration, prepare
from .states import check_states, state_basis
from .errors import FieldError
from .params import Params


@dataclass(frozen=True)
class Orbit:
    """A period-p orbit of the stroboscopic map P (t = k T)."""

    converged: bool
    period: int
    fixed_point: np.ndarray  # (4N,) x with P^p(x) = x
    cycle: np.ndarray  # (p, 4N) x, P(x), ..., P^(p-1)(x)
    multipliers: np.ndarray  # (2N + 2,) complex, by decreasing modulus (neutral ones excluded)
    residual: float  # |P^p(x) - x|_inf / max(1, |x|_inf)
    iterations: int
    diverged: bool

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(self.multipliers).max()) if self.converged else float("nan")

    @property
    def stable(self) -> bool:
        return self.converged and self.spectral_radius < 1.0


def shoot(params: Params, x0: np.ndarray, period: int, **settings: object) -> Orbit:
    """Solve P^period(x) = x by Newton from x0 (a state on the kinematic constraint).
    Settings: `newton_iters`, `newton_tol` and the integration fields of `Integration`."""
    cfg = Integration(**settings)  # type: ignore[arg-type]
    x0 = check_states(params, x0)[0]
    if not (isinstance(period, (int, np.integer)) and period >= 1):
        raise FieldError("period", f"must be an integer >= 1, got {period!r}")
    prep = prepare(params, cfg)
    n = params.n_planets
    basis = state_basis(params, cfg, x0[None, :])
    x = np.empty(4 * n)
    mult = np.full((basis.shape[0], 2), np.nan)
    status, res, iters = K.shoot_one(n, x0, int(period), prep.g, prep.model, prep.model_lin, basis,
                                     cfg.event_location, cfg.newton_iters, cfg.newton_tol, cfg.bound, x, mult)
    converged = status == K.S_CONVERGED
    cycle = np.full((int(period), 4 * n), np.nan)
    if converged:
        cycle[0] = x
        for j in range(1, int(period)):
            cycle[j] = _advance(params, cycle[j - 1], prep, cfg)
    else:
        x[:] = np.nan
    return Orbit(converged, int(period), x, cycle, mult[:, 0] + 1j * mult[:, 1], float(res), int(iters),
                 status == K.S_DIVERGED)


def _advance(params: Params, y: np.ndarray, prep, cfg: Integration) -> np.ndarray:
    n = params.n_planets
    buf = np.empty((len(prep.grid.tau0) + 4 * K.MAX_EVENTS_PER_STEP + 2, 4 * n + 1))
    count = K.dense_periods(n, y, 1, prep.g, prep.model, prep.model_lin, cfg.event_location, cfg.bound, buf, 0.0)
    return buf[count - 1, 1:].copy()


def monodromy(params: Params, x0: np.ndarray, n_periods: int = 1, **settings: object) -> np.ndarray:
    """The full 4N x 4N derivative of P^n_periods at x0: M[:, j] = d P / d x_j, from the
    variational equations integrated with the state and saltation matrices at every
    state-triggered switch (time-triggered stiffness jumps need none)."""
    cfg = Integration(**settings)  # type: ignore[arg-type]
    x0 = check_states(params, x0)[0]
    prep = prepare(params, cfg)
    n = params.n_planets
    out = np.empty((4 * n, 4 * n))
    ok = K.monodromy_one(n, x0, int(n_periods), prep.g, prep.model, prep.model_lin, cfg.event_location, cfg.bound, out)
    if not ok:
        raise FieldError("x0", "the trajectory left the divergence bound")
    return out.T.copy()


def period_map(params: Params, x0: np.ndarray, n_periods: int = 1, **settings: object) -> np.ndarray:
    """P^n_periods(x0): the state after n_periods excitation periods."""
    cfg = Integration(**settings)  # type: ignore[arg-type]
    x0 = check_states(params, x0)[0]
    prep = prepare(params, cfg)
    n = params.n_planets
    buf = np.empty((int(n_periods) * (len(prep.grid.tau0) + 4 * K.MAX_EVENTS_PER_STEP) + 2, 4 * n + 1))
    count = K.dense_periods(n, x0, int(n_periods), prep.g, prep.model, prep.model_lin, cfg.event_location, cfg.bound,
                            buf, 0.0)
    return buf[count - 1, 1:].copy()
