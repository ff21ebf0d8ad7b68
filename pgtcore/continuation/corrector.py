"""The pseudo-arclength corrector: Newton on (G = 0, a linear condition), the corrected point
with its tangent, multipliers, contacts and cycle."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import FieldError
from .contacts import Contacts, contacts_of
from .period_map import _PeriodMap
from .settings import Settings
from .signatures import Signature, signature


@dataclass
class _Point:
    z: np.ndarray
    lam: float
    x: np.ndarray
    tangent: np.ndarray  # unit (dz, dlam)
    multipliers: np.ndarray
    residual: float
    iterations: int
    contacts: Contacts | None
    jac: np.ndarray
    cycle: np.ndarray  # (p, 4N)

    @property
    def u(self) -> np.ndarray:
        return np.append(self.z, self.lam)

    @property
    def n_unstable(self) -> int:
        return int((np.abs(self.multipliers) > 1.0).sum())

    @property
    def signature(self) -> Signature:
        return signature(self.multipliers)


class _Corrector:
    """One orbit on a branch: the pseudo-arclength corrector, the tangent and multipliers of a
    corrected point, and the corrector along the tangent or at a given parameter."""

    def __init__(self, pmap: _PeriodMap, st: Settings, bounds: tuple[float, float]) -> None:
        self.pmap = pmap
        self.st = st
        self.lo, self.hi = min(bounds), max(bounds)
        self.failure = ""  # why the last corrector failed, for the messages that report it
        self.refined = 0  # steps taken again by the event-driven refinement (Settings.event_ds)

    def correct(self, u_pred: np.ndarray, row: np.ndarray, target: float,
                extra: Callable[[np.ndarray], tuple[float, np.ndarray]] | None = None) -> _Point | None:
        """Newton on G(z, lam) = 0 with the linear condition row . u = target; None if it fails."""
        pm, st = self.pm_st()
        u = u_pred.copy()
        history: list[float] = []
        for it in range(st.max_iters + 1):
            z, lam = u[:-1], float(u[-1])
            try:
                x, y, jac, g_lam, finite = pm.linearised(z, lam, st.fd_step)
            except FieldError as err:  # the parameter left the model's range (omega <= 0, ...)
                self.failure = f"the parameter left the model's range ({err.message})"
                return None
            if not finite:
                self.failure = f"the orbit left the divergence bound {pm.cfg.bound:g} within {pm.period} period(s)"
                return None
            res = float(np.abs(y - x).max() / max(1.0, np.abs(x).max()))
            cond = float(row @ u - target)
            a = np.zeros((pm.d + 1, pm.d + 1))
            a[:pm.d, :pm.d] = jac - np.eye(pm.d)
            a[:pm.d, pm.d] = g_lam
            a[pm.d] = row
            if res <= st.newton_tol and abs(cond) <= 1e-9 * max(1.0, abs(target)):
                return self._point(z, lam, x, a, jac, res, it)
            if it == st.max_iters:
                self.failure = f"no convergence in {st.max_iters} Newton iterations (residual {res:.2e})"
                return None
            history.append(res)
            if len(history) >= 4 and res > 0.5 * history[-3]:
                self.failure = f"the Newton residual stopped decreasing at {res:.2e} (iteration {it})"
                return None
            rhs = np.append(-(pm.basis @ (y - x)), -cond)
            try:
                du = np.linalg.solve(a, rhs)
            except np.linalg.LinAlgError:
                self.failure = "a singular Newton matrix"
                return None
            u = u + du
            if not np.isfinite(u).all() or np.abs(pm.basis.T @ u[:-1]).max() > pm.cfg.bound:
                self.failure = f"a Newton step left the divergence bound {pm.cfg.bound:g}"
                return None
        return None

    def pm_st(self) -> tuple[_PeriodMap, Settings]:
        return self.pmap, self.st

    def _point(self, z: np.ndarray, lam: float, x: np.ndarray, a: np.ndarray, jac: np.ndarray, res: float,
               it: int) -> _Point:
        # the tangent: the null vector of [G_z, G_lam], from the bordered system with the row
        b = np.zeros(len(z) + 1)
        b[-1] = 1.0
        try:
            t = np.linalg.solve(a, b)
        except np.linalg.LinAlgError:
            t = np.linalg.svd(a[:-1])[2][-1]
        t /= np.linalg.norm(t)
        lam_ = np.linalg.eigvals(jac)
        mult = lam_[np.argsort(-np.abs(lam_), kind="stable")]
        contacts = None
        if self.st.contacts:
            tt, yy = self.pmap.dense(x, lam)
            p = self.pmap.params_at(lam)
            contacts = contacts_of(tt, yy, self.pmap.n, p.D1, p.D2)
        return _Point(z.copy(), lam, x.copy(), t, mult, res, it, contacts, jac, self.pmap.last_cycle.copy())

    def orient(self, point: _Point, reference: np.ndarray) -> _Point:
        if point.tangent @ reference < 0:
            point.tangent = -point.tangent
        return point

    def step(self, point: _Point, ds: float) -> _Point | None:
        u0 = point.u
        new = self.correct(u0 + ds * point.tangent, point.tangent, float(point.tangent @ u0) + ds)
        if new is None:
            return None
        return self.orient(new, point.tangent)

    def _at_parameter(self, a: _Point, b: _Point, value: float) -> _Point | None:
        """The orbit at exactly lam = value between a and b (the branch's end at a bound)."""
        w = (value - a.lam) / (b.lam - a.lam)
        guess = (1 - w) * a.u + w * b.u
        row = np.zeros(len(guess))
        row[-1] = 1.0
        point = self.correct(guess, row, value)
        return None if point is None else self.orient(point, a.tangent)

    def _along(self, a: _Point, sigma: float, guess: np.ndarray | None = None) -> _Point | None:
        u0 = a.u
        start = u0 + sigma * a.tangent if guess is None else guess
        point = self.correct(start, a.tangent, float(a.tangent @ u0) + sigma)
        return None if point is None else self.orient(point, a.tangent)
