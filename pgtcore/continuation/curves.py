"""Two-parameter curves of folds, branch points, period doublings and grazings: the defining
condition, the extended system in (z, lam, lam2) with its corrector, and `continue_curve`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..errors import FieldError
from ..integration import Integration
from ..params import Params
from .contacts import _hermite_extremum
from .parameters import targets_of
from .period_map import _PeriodMap
from .results import Bifurcation

CURVE_KINDS = ("fold", "branch-point", "period-doubling", "grazing")


@dataclass(frozen=True)
class Curve:
    """A curve of codimension-one points in two parameters: folds (a multiplier +1),
    period doublings (-1) or grazings (an extremum of mesh `mesh` at level +-D). Points run
    along the curve through the start (index `start`)."""

    kind: str
    parameters: tuple[tuple[str, ...], tuple[str, ...]]
    period: int
    values: np.ndarray  # (m, 2) the two parameters
    states: np.ndarray  # (m, 4N)
    multipliers: np.ndarray  # (m, d)
    residual: np.ndarray  # (m,) the orbit's relative residual
    condition: np.ndarray  # (m,) the defining condition's value (bordered test function or x_ext - level)
    start: int
    stop: tuple[str, str]  # why each end stops

    def __len__(self) -> int:
        return len(self.values)


class _Condition:
    """The scalar that vanishes on the curve, smooth through it."""

    def __init__(self, kind: str, jac: np.ndarray, evidence: dict[str, Any], n: int) -> None:
        self.kind = kind
        self.n = n
        if kind in ("fold", "branch-point", "period-doubling"):
            shift = -1.0 if kind != "period-doubling" else 1.0
            u, _, vt = np.linalg.svd(jac + shift * np.eye(len(jac)))
            self.shift, self.b, self.c = shift, u[:, -1].copy(), vt[-1].copy()
        else:
            self.mesh, self.level_sign = int(evidence["mesh"]), int(evidence["level"])

    def __call__(self, pm: _PeriodMap, x: np.ndarray, lam: float, jac: np.ndarray) -> float:
        if self.kind != "grazing":
            d = len(jac)
            a = np.zeros((d + 1, d + 1))
            a[:d, :d] = jac + self.shift * np.eye(d)
            a[:d, d] = self.b
            a[d, :d] = self.c
            rhs = np.zeros(d + 1)
            rhs[d] = 1.0
            return float(np.linalg.solve(a, rhs)[d])
        t, y = pm.dense(x, lam)
        p = pm.params_at(lam)
        n, m = self.n, self.mesh
        col = m if m < n else 2 * n + (m - n)
        level = self.level_sign * (p.D1 if m < n else p.D2)
        xm, vm = y[:, col], y[:, col + n]
        turn = np.nonzero((np.sign(vm[:-1]) * np.sign(vm[1:]) < 0) & (np.diff(t) > 0))[0]
        if not len(turn):
            return float(np.abs(xm - level).min())
        ext = _hermite_extremum(xm[turn], vm[turn], xm[turn + 1], vm[turn + 1], np.diff(t)[turn])
        return float(ext[np.argmin(np.abs(ext - level))] - level)


class _CurveProblem:
    """The extended system of a curve through `bif`: the period maps at each value of the second
    parameter (cached), the defining condition, its Newton corrector and one half of the curve."""

    def __init__(self, params: Params, bif: Bifurcation, t1: tuple[str, ...], t2: tuple[str, ...], cfg: Integration,
                 lam2: float, box: tuple, fd_step: float, newton_tol: float) -> None:
        self.params, self.bif, self.t1, self.t2, self.cfg = params, bif, t1, t2, cfg
        self.box, self.fd_step, self.newton_tol = box, fd_step, newton_tol
        self.maps: dict[float, _PeriodMap] = {}
        self.base = self.pmap(lam2)
        self.d = self.base.d
        _, _, jac0, _, _ = self.base.linearised(self.base.basis @ self.bif.state, self.bif.value, self.fd_step)
        self.cond = _Condition(self.bif.kind, jac0, self.bif.evidence, self.params.n_planets)

    def pmap(self, l2: float) -> _PeriodMap:
        pm = self.maps.get(l2)
        if pm is None:
            pm = _PeriodMap(self.params.replace(**{t: float(l2) for t in self.t2}), self.t1, self.bif.period, self.cfg)
            if self.maps:
                ref = next(iter(self.maps.values()))
                pm._monodromy, pm._images, pm._dense = ref._monodromy, ref._images, ref._dense
            if len(self.maps) > 64:
                self.maps.clear()
            self.maps[l2] = pm
        return pm

    def system(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, np.ndarray] | None:
        """(F, its Jacobian in (z, lam, lam2) less the arclength row, residual, x, multipliers)."""
        z, l1, l2 = w[:self.d], float(w[self.d]), float(w[self.d + 1])
        try:
            pm = self.pmap(l2)
            x, y, jac, g1, ok = pm.linearised(z, l1, self.fd_step)
            if not ok:
                return None
            h2 = self.fd_step * max(1.0, abs(l2))
            g2 = pm.basis @ (self.pmap(l2 + h2).image(x, l1)[-1] - self.pmap(l2 - h2).image(x, l1)[-1]) / (2 * h2)
            c0 = self.cond(pm, x, l1, jac)
            grad = np.empty(self.d + 2)
            for j in range(self.d + 2):
                h = self.fd_step * (1.0 if j < self.d else max(1.0, abs(w[j])))
                vals = []
                for sgn in (1.0, -1.0):
                    wj = w.copy()
                    wj[j] += sgn * h
                    pj = self.pmap(float(wj[self.d + 1]))
                    xj, _, jj, _, okj = pj.linearised(wj[:self.d], float(wj[self.d]), self.fd_step) if (
                        self.bif.kind != "grazing") else (pj.basis.T @ wj[:self.d], None, jac, None, True)
                    if not okj:
                        return None
                    vals.append(self.cond(pj, xj, float(wj[self.d]), jj))
                grad[j] = (vals[0] - vals[1]) / (2 * h)
        except FieldError:
            return None
        f = np.append(pm.basis @ (y - x), c0)
        a = np.zeros((self.d + 1, self.d + 2))
        a[:self.d, :self.d] = jac - np.eye(self.d)
        a[:self.d, self.d], a[:self.d, self.d + 1] = g1, g2
        a[self.d] = grad
        res = float(np.abs(y - x).max() / max(1.0, np.abs(x).max()))
        lam = np.linalg.eigvals(jac)
        return f, a, res, x, lam[np.argsort(-np.abs(lam), kind="stable")]

    def correct(self, w: np.ndarray, row: np.ndarray, target: float) -> tuple | None:
        history: list[float] = []
        for it in range(9):
            s = self.system(w)
            if s is None:
                return None
            f, a, res, x, mult = s
            c = float(row @ w - target)
            if res <= self.newton_tol and abs(f[-1]) <= 1e-9 and abs(c) <= 1e-9:
                full = np.vstack([a, row])
                rhs = np.zeros(self.d + 2)
                rhs[-1] = 1.0
                try:
                    t = np.linalg.solve(full, rhs)
                except np.linalg.LinAlgError:
                    t = np.linalg.svd(a)[2][-1]
                return w.copy(), t / np.linalg.norm(t), res, x, mult, float(f[-1]), it
            history.append(res + abs(f[-1]))
            if len(history) >= 4 and history[-1] > 0.5 * history[-3]:
                return None
            try:
                dw = np.linalg.solve(np.vstack([a, row]), -np.append(f, c))
            except np.linalg.LinAlgError:
                return None
            w = w + dw
            if not np.isfinite(w).all():
                return None
        return None

    def start(self, lam2: float) -> tuple:
        """The curve's first point: the located `bif` corrected at the second parameter's start value."""
        row2 = np.zeros(self.d + 2)
        row2[self.d + 1] = 1.0
        first = self.correct(np.concatenate([self.base.basis @ self.bif.state, [self.bif.value, lam2]]), row2, lam2)
        if first is None:
            raise FieldError("bifurcation", f"the {self.bif.kind} condition has no solution near {'/'.join(self.t1)} = "
                             f"{self.bif.value:g}, {'/'.join(self.t2)} = {lam2:g}")
        return first

    def inside(self, w: np.ndarray) -> bool:
        return bool(self.box[0][0] <= w[self.d] <= self.box[0][1] and self.box[1][0] <= w[self.d + 1] <= self.box[1][1])

    def half(self, first: tuple, sign: float, ds: float, ds_min: float, ds_max: float, max_points: int,
             on_point: Callable[[int, float], None] | None = None, before: int = 0) -> tuple[list[tuple], str]:
        """The points from `first` along sign x its tangent, and why they stop; `on_point` is
        told `before` + the points so far and the first parameter's value after each."""
        pts = [first]
        tangent = sign * first[1]
        step, why = ds, "max_points"
        while len(pts) < max_points:
            w0 = pts[-1][0]
            got = self.correct(w0 + step * tangent, tangent, float(tangent @ w0) + step)
            if got is None:
                step *= 0.5
                if step < ds_min:
                    why = "step_too_small"
                    break
                continue
            if got[1] @ tangent < 0:
                got = (got[0], -got[1], *got[2:])
            if not self.inside(got[0]):
                why = "bounds"
                break
            pts.append(got)
            tangent = got[1]
            if on_point is not None:
                on_point(before + len(pts), float(got[0][self.d]))
            if got[6] < 3:
                step = min(ds_max, step * 1.5)
        return pts, why


def _curve_arguments(params: Params, bif: Bifurcation, parameter: str | Sequence[str], second: str | Sequence[str],
                     bounds: tuple[float, float], bounds2: tuple[float, float], settings: dict[str, object]
                     ) -> tuple[tuple[str, ...], tuple[str, ...], Integration, float, tuple]:
    """The arguments of `continue_curve` checked: the two parameters' fields, the integration
    settings, the second parameter's start value and the box."""
    if bif.kind not in CURVE_KINDS:
        raise FieldError("bifurcation", f"two-parameter curves of {', '.join(CURVE_KINDS)}; got {bif.kind}")
    t1, t2 = targets_of(parameter), targets_of(second)
    if set(t1) & set(t2):
        raise FieldError("second", f"must differ from the continued parameter {'/'.join(t1)}")
    cfg = Integration(**settings)  # type: ignore[arg-type]
    lam2 = float(getattr(params, t2[0]))
    box = ((min(bounds), max(bounds)), (min(bounds2), max(bounds2)))
    if not box[1][0] <= lam2 <= box[1][1]:
        raise FieldError("bounds2", f"must contain the start value {lam2:g} of {'/'.join(t2)}")
    return t1, t2, cfg, lam2, box


def _curve_of(bif: Bifurcation, t1: tuple[str, ...], t2: tuple[str, ...], d: int,
              halves: list[tuple[list[tuple], str]]) -> Curve:
    """The two halves joined into one Curve, running through the start."""
    ordered = halves[1][0][::-1] + halves[0][0][1:]
    return Curve(kind=bif.kind, parameters=(t1, t2), period=bif.period,
                 values=np.array([[p[0][d], p[0][d + 1]] for p in ordered]),
                 states=np.array([p[3] for p in ordered]), multipliers=np.array([p[4] for p in ordered]),
                 residual=np.array([p[2] for p in ordered]), condition=np.array([p[5] for p in ordered]),
                 start=len(halves[1][0]) - 1, stop=(halves[1][1], halves[0][1]))


def continue_curve(params: Params, bif: Bifurcation, parameter: str | Sequence[str], second: str | Sequence[str],
                   bounds: tuple[float, float], bounds2: tuple[float, float], *, ds: float = 0.01,
                   ds_min: float = 1e-5, ds_max: float = 0.05, max_points: int = 200, newton_tol: float = 1e-10,
                   fd_step: float = 1e-6, on_point: Callable[[int, float], None] | None = None,
                   **settings: object) -> Curve:
    """Continue a located fold, branch point, period doubling or grazing `bif` of a branch in
    `parameter` (which `params` was continued in) together with `second`, both ways from it,
    within `bounds` x `bounds2`. The unknowns are (z, lam, lam2); the equations G = 0, the
    defining condition (a bordered test function of J -+ I, or the extremum minus the level)
    and the pseudo-arclength row; the condition's gradient by central differences.
    `on_point(points, value)` is told after every point of either half (progress only)."""
    t1, t2, cfg, lam2, box = _curve_arguments(params, bif, parameter, second, bounds, bounds2, dict(settings))
    problem = _CurveProblem(params, bif, t1, t2, cfg, lam2, box, fd_step, newton_tol)
    first = problem.start(lam2)
    ahead = problem.half(first, 1.0, ds, ds_min, ds_max, max_points, on_point)
    halves = [ahead, problem.half(first, -1.0, ds, ds_min, ds_max, max_points, on_point, len(ahead[0]) - 1)]
    return _curve_of(bif, t1, t2, problem.d, halves)
