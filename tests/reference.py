"""An independent slow reference: Eq. (18) integrated by scipy's DOP853 at tight tolerance,
with terminal events at x = +-D and restarts at every known jump. Frictionless by default
(h = 1); engagement functions h(t) can be passed in. Shares nothing with pgtcore's kernel
but the inputs."""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp


class ReferencePGT:
    def __init__(self, p, k_sun: Callable[[float], np.ndarray], k_ring: Callable[[float], np.ndarray],
                 jump_times: np.ndarray, h: Callable[[float], dict] | None = None):
        """k_sun(t), k_ring(t): per-planet stiffness at time t; jump_times: discontinuities
        within one period [0, T); h(t): per-planet arrays h_s, h_ps, h_2s, h_r, h_pr."""
        self.h = h
        self.p = p
        self.n = p.n_planets
        self.k_sun, self.k_ring = k_sun, k_ring
        self.T = 2 * np.pi / p.omega
        self.jumps = np.unique(np.concatenate([[0.0], np.mod(jump_times, self.T)]))

    def forces(self, t, y, regime):
        p, n = self.p, self.n
        xs, vs, xr, vr = y[:n], y[n : 2 * n], y[2 * n : 3 * n], y[3 * n :]
        rs, rr = regime[:n], regime[n:]
        fs = np.where(rs == 0, 0.0, self.k_sun(t) * (xs - rs * p.D1) + p.zeta_s * vs)
        fr = np.where(rr == 0, 0.0, self.k_ring(t) * (xr - rr * p.D2) + p.zeta_r * vr)
        return fs, fr

    def rhs(self, t, y, regime):
        p, n = self.p, self.n
        fs, fr = self.forces(t, y, regime)
        one = np.ones(n)
        h = self.h(t) if self.h is not None else dict(h_s=one, h_ps=one, h_2s=one, h_r=one, h_pr=one)
        cos = np.cos(p.omega * t)
        ring_sum = p.o_c * (h["h_r"] * fr).sum()
        planet = p.o_p * (h["h_ps"] * fs - h["h_pr"] * fr)
        acc_s = p.F1 - p.eps1 * p.omega**2 * cos - (p.o_s * (h["h_s"] * fs).sum() + ring_sum + planet)
        acc_r = p.F2 - p.eps2 * p.omega**2 * cos - (-planet + p.o_c * (h["h_2s"] * fs).sum() + ring_sum)
        return np.concatenate([y[n : 2 * n], acc_s, y[3 * n :], acc_r])

    def _regime(self, y):
        n, p = self.n, self.p
        x = np.concatenate([y[:n], y[2 * n : 3 * n]])
        d = np.array([p.D1] * n + [p.D2] * n)
        return np.where(x >= d, 1, np.where(x <= -d, -1, 0))

    def poincare(self, y0: np.ndarray, periods: int, rtol: float = 1e-12, atol: float = 1e-13) -> np.ndarray:
        n, p = self.n, self.p
        y = np.asarray(y0, float).copy()
        regime = self._regime(y)
        out = []
        index = np.concatenate([np.arange(n), 2 * n + np.arange(n)])
        levels = np.array([p.D1] * n + [p.D2] * n)
        for k in range(periods):
            bounds = np.concatenate([k * self.T + self.jumps, [(k + 1) * self.T]])
            for a, b in zip(bounds[:-1], bounds[1:]):
                t = a
                while t < b - 1e-13:
                    events = []
                    for m in range(2 * n):
                        # only the way out of the current regime counts: a restart on the
                        # boundary moving inwards is not re-detected
                        if regime[m] == 1:
                            def ev(tt, yy, *_, m=m):
                                return yy[index[m]] - levels[m]
                            ev.direction = -1.0
                        elif regime[m] == -1:
                            def ev(tt, yy, *_, m=m):
                                return yy[index[m]] + levels[m]
                            ev.direction = 1.0
                        else:
                            def ev(tt, yy, *_, m=m):
                                return yy[index[m]] ** 2 - levels[m] ** 2
                            ev.direction = 1.0
                        ev.terminal = True
                        events.append(ev)
                    sol = solve_ivp(self.rhs, (t, b), y, method="DOP853", rtol=rtol, atol=atol,
                                    events=events, args=(regime,))
                    y = sol.y[:, -1].copy()
                    t_new = sol.t[-1]
                    if sol.status == 1:
                        # switch every mesh that sits on a boundary, by the direction of motion
                        x = y[index]
                        v = y[index + n]
                        on_hi = np.abs(x - levels) < 1e-9
                        on_lo = np.abs(x + levels) < 1e-9
                        regime = np.where(on_hi, np.where(v > 0, 1, 0), regime)
                        regime = np.where(on_lo, np.where(v < 0, -1, 0), regime)
                        if t_new - t < 1e-13:  # event re-found at the restart point: step past it
                            t_new = t + 1e-12
                    t = t_new
            out.append(y.copy())
        return np.array(out)
