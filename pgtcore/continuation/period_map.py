"""The period map P^p over the constraint subspace: its images, its Jacobian (the monodromy
with saltation), its parameter derivative and the dense orbit."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import _kernel as K
from ..integration import Integration, effective_steps_per_period, model_vector, prepare
from ..params import Params
from ..states import state_basis


class _PeriodMap:
    """P^p over the constraint subspace as a function of (z, lam): the images, the
    monodromy, the parameter derivative, and the dense orbit for contacts and extremes."""

    def __init__(self, params: Params, targets: tuple[str, ...], period: int, cfg: Integration) -> None:
        self.base = params
        self.targets = targets
        self.period = int(period)
        self.cfg = cfg
        self.n = params.n_planets
        self.nd = 4 * self.n
        self.basis = np.ascontiguousarray(state_basis(params, cfg))
        self.d = self.basis.shape[0]
        self._grids: dict[tuple, tuple] = {}
        self._monodromy = K.monodromy_one
        self._images = K.poincare_periods
        self._dense = K.dense_periods
        self.evaluations = 0
        self.last_cycle = np.empty((0, self.nd))  # x, P(x), ..., P^(p-1)(x) of the last linearisation

    def params_at(self, lam: float) -> Params:
        return self.base.replace(**{t: float(lam) for t in self.targets})

    def _setup(self, lam: float, spp: int | None = None) -> tuple[tuple, np.ndarray, np.ndarray, int]:
        p = self.params_at(lam)
        if spp is None:
            spp = effective_steps_per_period(p, self.cfg)
        key = (spp, p.mu_s, p.mu_r)
        g = self._grids.get(key)
        if g is None:
            # the coefficient table depends on the grid and the friction coefficients only
            # (integration.prepare); at least steps_per_period = spp with a looser natural bound
            # gives exactly spp steps
            fixed = replace(self.cfg, steps_per_period=spp, steps_per_natural_period=8)
            prep = prepare(p, fixed)
            g = (prep.g, prep.steps_per_period)
            self._grids[key] = g
        return g[0], model_vector(p, self.cfg.bound), model_vector(p, self.cfg.bound, linear=True), spp

    def image(self, x: np.ndarray, lam: float, spp: int | None = None, periods: int | None = None) -> np.ndarray:
        g, model, model_lin, _ = self._setup(lam, spp)
        count = self.period if periods is None else periods
        out = np.full((count, self.nd), np.nan)
        self._images(self.n, x, count, g, model, model_lin, self.cfg.event_location, self.cfg.bound, out)
        self.evaluations += 1
        return out

    def linearised(self, z: np.ndarray, lam: float, h_rel: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
        """(x, P^p(x), J = B M B^T, G_lam) at x = B^T z; False if the orbit left the bound."""
        x = self.basis.T @ z
        g, model, model_lin, spp = self._setup(lam)
        mono = np.empty((self.nd, self.nd))
        ok = self._monodromy(self.n, x, self.period, g, model, model_lin, self.cfg.event_location, self.cfg.bound,
                             mono)
        images = self.image(x, lam, spp)
        y = images[-1]
        self.last_cycle = np.vstack([x[None], images[:-1]])
        h = h_rel * max(1.0, abs(lam))
        # the same step grid on both sides: the map, not the grid, is differentiated
        up, down = self.image(x, lam + h, spp)[-1], self.image(x, lam - h, spp)[-1]
        g_lam = self.basis @ (up - down) / (2.0 * h)
        jac = self.basis @ mono.T @ self.basis.T  # rows of `mono` are M e_j
        finite = bool(ok) and bool(np.isfinite(y).all() and np.isfinite(jac).all() and np.isfinite(g_lam).all())
        return x, y, jac, g_lam, finite

    def dense(self, x: np.ndarray, lam: float) -> tuple[np.ndarray, np.ndarray]:
        g, model, model_lin, spp = self._setup(lam)
        steps = len(g[0])
        buf = np.empty((self.period * (steps + 4 * K.MAX_EVENTS_PER_STEP) + 2, self.nd + 1))
        count = self._dense(self.n, x, self.period, g, model, model_lin, self.cfg.event_location, self.cfg.bound,
                            buf, 0.0)
        return buf[:count, 0].copy(), buf[:count, 1:].copy()
