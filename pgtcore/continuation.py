"""Continuation of periodic orbits of the period map in one parameter, bifurcations located
and typed along a branch, branch switching at a period doubling, and two-parameter curves of
folds, period doublings and grazings (docs/model.md, "Continuation").

A period-p orbit is a zero of G(z, lam) = B P^p(B^T z; lam) - z, z in the kinematic-constraint
subspace (rows of B, `state_basis`), lam the continued parameter (one Params field, or several
set alike: eps sets eps1 and eps2). The branch is followed by Keller's pseudo-arclength
method: a tangent predictor and a Newton corrector on (G = 0, t . (u - u_k) = ds), so folds
are passed. G_z = B M B^T - I comes from the monodromy M of the variational equations with
saltation (pgtcore._kernel); G_lam by central differences at a fixed step grid, checked
against the branch itself in tests/physics/test_continuation.py.

Events between two accepted points are found by sign changes and located by the corrector
itself (the arclength from the left point is the unknown of a bracketing search), so a
located point is an orbit to the Newton tolerance:

- a multiplier leaving or entering the unit circle: `fold` (real, through +1, where the
  parameter turns), `branch-point` (real, through +1 without a turn: pitchfork, transcritical
  or symmetry breaking), `period-doubling` (real, through -1), `neimark-sacker` (a complex
  pair); the test function is |mu_k| - 1 of the k-th multiplier by modulus;
- `grazing`: the number of crossings of x = +-D of a mesh per cycle changes, the new
  crossings born where an extremum of the mesh coordinate touches the level with zero
  velocity (the evidence: the extremum's distance from the level at the located point);
  `contact-sequence`: a mesh's crossings per cycle keep their numbers but change their
  cyclic order (+D, -D, ...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Sequence

import numpy as np

from . import _kernel as K
from .errors import FieldError
from .integration import Integration, effective_steps_per_period, model_vector, prepare
from .states import check_states, state_basis
from .params import _DYNAMIC_FIELDS, Params

CONTINUABLE = tuple(sorted(_DYNAMIC_FIELDS))  # fields that leave the mesh tables alone
ALIASES = {"eps": ("eps1", "eps2"), "F": ("F1", "F2"), "zeta": ("zeta_s", "zeta_r"), "D": ("D1", "D2"),
           "mu": ("mu_s", "mu_r")}
KINDS = ("fold", "branch-point", "period-doubling", "neimark-sacker", "grazing", "contact-sequence")
STABILITY_KINDS = KINDS[:4]
LEVEL_EPS = 1e-10  # a dense sample this close to x = +-D sits on a located switch, not on a side
COMPLEX_TOL = 1e-6  # |Im mu| / |mu| below this: a real multiplier (eigvals of a real 8 x 8 matrix)


Signature = tuple[int, int, int, int, int, int]


def signature(multipliers: np.ndarray) -> Signature:
    """What the stability test functions say at one orbit: (the count of multipliers outside
    the unit circle, sign det(J - I), sign det(J + I), and of those outside: the complex
    ones, the real positive, the real negative). det(J -+ I) = prod(mu -+ 1) is real and
    changes sign exactly when an odd number of real multipliers passes +1 (fold, branch
    point) or -1 (period doubling); a complex pair never changes it (|mu -+ 1|^2 > 0). The
    last three say which kind of multiplier is outside, so that a pair going in while a
    real one goes out (the count 2 -> 1) is not taken for one period doubling."""
    mu = np.asarray(multipliers, dtype=complex)
    plus, minus = float(np.prod(mu - 1.0).real), float(np.prod(mu + 1.0).real)
    out = mu[np.abs(mu) > 1.0]
    real = np.abs(out.imag) <= COMPLEX_TOL * np.abs(out)
    return (len(out), 1 if plus >= 0 else -1, 1 if minus >= 0 else -1, int((~real).sum()),
            int((real & (out.real > 0)).sum()), int((real & (out.real < 0)).sum()))


def crossing(left: Signature, right: Signature) -> str | None:
    """The one event that takes signature `left` to `right`: "" none, "plus" a real multiplier
    through +1 (fold or branch point: the count and the real positive ones outside change by
    1, det(J - I) its sign), "minus" through -1 (period doubling: by 1, det(J + I)), "double"
    two at once with neither determinant changing (a complex pair, Neimark-Sacker, or a real
    double multiplier of the planets' symmetry: by 2); None where no single event explains it
    (two events in one step, or multipliers colliding outside the circle: refined)."""
    if left == right:
        return ""
    dn = abs(right[0] - left[0])
    dp, dm = left[1] != right[1], left[2] != right[2]
    dc, dpos, dneg = (abs(right[i] - left[i]) for i in (3, 4, 5))
    if dn == 1 and dp and not dm and (dc, dpos, dneg) == (0, 1, 0):
        return "plus"
    if dn == 1 and dm and not dp and (dc, dpos, dneg) == (0, 0, 1):
        return "minus"
    if dn == 2 and not dp and not dm and sorted((dc, dpos, dneg)) == [0, 0, 2]:
        return "double"
    return None


def _stability_changed(a: Signature, b: Signature) -> bool:
    """A multiplier crossed the unit circle between a and b (not merely two colliding outside)."""
    return a[:3] != b[:3]


def targets_of(parameter: str | Sequence[str]) -> tuple[str, ...]:
    """The Params fields a continuation parameter sets (an alias sets its pair alike)."""
    names = ALIASES.get(parameter, (parameter,)) if isinstance(parameter, str) else tuple(parameter)
    for name in names:
        if name not in CONTINUABLE:
            raise FieldError("parameter", f"{name!r} cannot be continued; one of {', '.join(CONTINUABLE)} or an "
                             f"alias ({', '.join(ALIASES)})")
    if not names:
        raise FieldError("parameter", "no parameter given")
    return tuple(names)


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


@dataclass(frozen=True)
class Contacts:
    """The contact pattern of one orbit: per mesh m (0..N-1 sun meshes, N..2N-1 ring meshes)
    the extremes of its coordinate over the cycle, the crossings of x = +D and x = -D per
    cycle, their order (a cyclic word of (mesh, level) events from t = 0), and the interior
    extremum closest to either level (grazing distance)."""

    x_min: np.ndarray  # (2N,)
    x_max: np.ndarray  # (2N,)
    crossings: np.ndarray  # (2N, 2) int: crossings of +D, of -D per cycle
    sequence: tuple[tuple[int, int], ...]  # (mesh, +1 | -1) in time order
    graze: np.ndarray  # (2N, 2): |interior extremum - level| closest to +D, to -D

    def word(self) -> tuple[tuple[int, ...], ...]:
        """Per mesh, the cyclic word of the levels it crosses (+1 for +D, -1 for -D) as its least
        rotation: the choice of t = 0 and the interleaving of different meshes (no
        bifurcation: crossings of different meshes pass each other smoothly) drop out."""
        meshes = len(self.x_min)
        out = []
        for m in range(meshes):
            s = tuple(level for mesh, level in self.sequence if mesh == m)
            out.append(min((s[i:] + s[:i] for i in range(len(s))), default=()))
        return tuple(out)


def contacts_of(t: np.ndarray, y: np.ndarray, n: int, d1: float, d2: float) -> Contacts:
    """The contact pattern of a dense orbit (step ends and located switches)."""
    meshes = 2 * n
    xm = np.concatenate([y[:, :n], y[:, 2 * n:3 * n]], axis=1)
    vm = np.concatenate([y[:, n:2 * n], y[:, 3 * n:]], axis=1)
    levels = np.array([d1] * n + [d2] * n)
    crossings = np.zeros((meshes, 2), dtype=np.int64)
    events: list[tuple[float, int, int]] = []
    graze = np.full((meshes, 2), np.inf)
    # interior extrema from the cubic Hermite interpolant of (x, v) on each step
    dt = np.diff(t)
    x0, x1, v0, v1 = xm[:-1], xm[1:], vm[:-1], vm[1:]
    turn = (np.sign(v0) * np.sign(v1) < 0) & (dt[:, None] > 0)
    ext_k, ext_m = np.nonzero(turn)
    ext = _hermite_extremum(x0[ext_k, ext_m], v0[ext_k, ext_m], x1[ext_k, ext_m], v1[ext_k, ext_m], dt[ext_k])
    for j, level_sign in enumerate((1.0, -1.0)):
        for m in range(meshes):
            level = level_sign * levels[m]
            s = xm[:, m] - level
            keep = np.abs(s) > LEVEL_EPS
            idx = np.nonzero(keep)[0]
            sg = np.sign(s[idx])
            change = np.nonzero(sg[1:] != sg[:-1])[0]
            crossings[m, j] = len(change)
            for c in change:
                events.append((float(t[idx[c + 1]]), m, int(level_sign)))
            sel = ext_m == m
            if sel.any():
                graze[m, j] = float(np.abs(ext[sel] - level).min())
    events.sort()
    return Contacts(xm.min(axis=0), xm.max(axis=0), crossings, tuple((m, s) for _, m, s in events), graze)


def _hermite_extremum(x0: np.ndarray, v0: np.ndarray, x1: np.ndarray, v1: np.ndarray, h: np.ndarray) -> np.ndarray:
    """x at the zero of the derivative of the cubic Hermite interpolant on [0, h] (v changes sign)."""
    # derivative of the Hermite cubic in th = s / h: a th^2 + b th + c (times 1/h)
    a = 3.0 * (2.0 * (x0 - x1) + h * (v0 + v1))
    b = 2.0 * (3.0 * (x1 - x0) - h * (2.0 * v0 + v1))
    c = h * v0
    with np.errstate(invalid="ignore", divide="ignore"):
        disc = np.sqrt(np.maximum(b * b - 4 * a * c, 0.0))
        r1 = np.where(np.abs(a) > 1e-300, (-b + disc) / (2 * a), -c / b)
        r2 = np.where(np.abs(a) > 1e-300, (-b - disc) / (2 * a), -c / b)
    th = np.where((r1 >= 0) & (r1 <= 1), r1, r2)
    th = np.clip(np.nan_to_num(th, nan=0.5), 0.0, 1.0)
    h00 = 2 * th**3 - 3 * th**2 + 1
    h10 = th**3 - 2 * th**2 + th
    h01 = -2 * th**3 + 3 * th**2
    h11 = th**3 - th**2
    return h00 * x0 + h10 * h * v0 + h01 * x1 + h11 * h * v1


@dataclass(frozen=True)
class Bifurcation:
    """A located event on a branch. `value` is the parameter, `state` the orbit's point at
    t = 0 there, `tolerance` the bracket left in arclength (which bounds the error in the
    parameter), `between` the indices of the branch points it lies between. `evidence`
    holds what makes the type true: the critical multiplier, the test function on both
    sides, the parameter's turn (folds); the mesh, the level and the extremum's distance
    from it (grazing)."""

    kind: str
    value: float
    state: np.ndarray
    period: int
    multipliers: np.ndarray
    tolerance: float
    between: tuple[int, int]
    evidence: dict[str, Any] = field(default_factory=dict)
    cycle: np.ndarray | None = None  # (p, 4N) its Poincare points: a period-p orbit is the same from any of them

    def same_as(self, other: "Bifurcation", tol: float = 1e-5) -> bool:
        """The same event (one row, however many branches or steps located it): the same kind
        and period, the parameter within `tol` (relative, >> the 1e-7 location bracket) and
        the orbit within 1e3 tol (relative) at one of its Poincare points."""
        if self.kind != other.kind or self.period != other.period:
            return False
        if abs(self.value - other.value) > tol * max(1.0, abs(self.value)):
            return False
        points = other.cycle if other.cycle is not None else other.state[None]
        scale = max(1.0, float(np.abs(self.state).max()))
        return bool((np.abs(points - self.state[None]).max(axis=1) <= 1e3 * tol * scale).any())


@dataclass(frozen=True)
class Branch:
    """A continued branch of period-`period` orbits, point by point along the arclength."""

    parameter: tuple[str, ...]
    period: int
    values: np.ndarray  # (m,) the parameter
    states: np.ndarray  # (m, 4N) the orbit's point at t = 0
    cycles: np.ndarray  # (m, p, 4N) its Poincare points x, P(x), ..., P^(p-1)(x)
    multipliers: np.ndarray  # (m, d) complex, by decreasing modulus
    residual: np.ndarray  # (m,) |P^p(x) - x|_inf / max(1, |x|_inf)
    arclength: np.ndarray  # (m,)
    iterations: np.ndarray  # (m,) corrector iterations
    tangents: np.ndarray  # (m, d + 1) unit tangent (dz, dlam) in the constraint coordinates z = B x
    x_min: np.ndarray  # (m, 2N) each mesh coordinate's minimum over the cycle
    x_max: np.ndarray  # (m, 2N)
    crossings: np.ndarray  # (m, 2N, 2) crossings of +D, -D per cycle
    bifurcations: tuple[Bifurcation, ...]
    stop: str  # why the branch ends
    evaluations: int  # period-map integrations used (monodromies and images)
    refined: int = 0  # steps taken again shorter by the event-driven refinement

    @property
    def spectral_radius(self) -> np.ndarray:
        return np.abs(self.multipliers).max(axis=1) if len(self.values) else np.empty(0)

    @property
    def stable(self) -> np.ndarray:
        return self.spectral_radius < 1.0

    def __len__(self) -> int:
        return len(self.values)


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


@dataclass(frozen=True)
class Settings:
    """How a branch is followed (every default is justified in docs/model.md, "Continuation").

    ds/ds_min/ds_max: the arclength step in (z, lam) (z the state's coordinates on the
    constraint subspace), adapted to the corrector's iterations (grow by `grow` below
    `fast_iters`, shrink by half on a failure or a turn of the tangent beyond `max_turn`
    radians). `newton_tol` the corrector's relative residual, `max_iters` its iterations.
    `fd_step` the relative step of the central difference in the parameter. `locate_tol`
    the bracket in arclength left around a located event (bounding its parameter error).

    Event-driven refinement (`locate` on): a step is taken again at half its length, down to
    `event_ds`, while its two ends differ by more than one crossing of the unit circle (the
    count of unstable multipliers and the signs of det(J -+ I), `crossing`), while the
    parameter turns without a multiplier through +1, or while a multiplier within `mu_step`
    of the unit circle at either end changes its modulus by more than `mu_step` (test
    functions near zero resolved in steps of at most mu_step).
    """

    ds: float = 0.01
    ds_min: float = 1e-6
    ds_max: float = 0.05
    grow: float = 1.5
    fast_iters: int = 3
    max_turn: float = 0.3
    max_points: int = 500
    newton_tol: float = 1e-10
    max_iters: int = 8
    fd_step: float = 1e-6
    locate_tol: float = 1e-7
    event_ds: float = 1e-4
    mu_step: float = 0.1
    locate: bool = True
    contacts: bool = True

    def __post_init__(self) -> None:
        for name in ("ds", "ds_min", "ds_max", "grow", "max_turn", "newton_tol", "fd_step", "locate_tol", "event_ds",
                     "mu_step"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise FieldError(name, f"must be a finite number > 0, got {v!r}")
        if not self.ds_min <= self.ds <= self.ds_max:
            raise FieldError("ds", f"must lie in [ds_min, ds_max] = [{self.ds_min}, {self.ds_max}], got {self.ds}")
        for name, low in (("max_points", 1), ("max_iters", 1), ("fast_iters", 1)):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= low):
                raise FieldError(name, f"must be an integer >= {low}, got {v!r}")


class _Tracer:
    """One branch's corrector, events and step control."""

    def __init__(self, pmap: _PeriodMap, st: Settings, bounds: tuple[float, float]) -> None:
        self.pmap = pmap
        self.st = st
        self.lo, self.hi = min(bounds), max(bounds)
        self.failure = ""  # why the last corrector failed, for the messages that report it
        self.refined = 0  # steps taken again by the event-driven refinement (Settings.event_ds)

    # -- one orbit ---------------------------------------------------------------------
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

    # -- the branch --------------------------------------------------------------------
    def run(self, first: _Point, direction: int, parameter: tuple[str, ...], period: int) -> Branch:
        st = self.st
        if first.tangent[-1] * direction < 0 or (first.tangent[-1] == 0 and direction < 0):
            first.tangent = -first.tangent
        points = [first]
        events: list[Bifurcation] = []
        ds = st.ds
        stop = "max_points"
        arclength = [0.0]
        while len(points) < st.max_points:
            last = points[-1]
            new = self.step(last, ds)
            turned = new is not None and float(new.tangent @ last.tangent) < math.cos(st.max_turn)
            if new is None or (turned and ds > st.ds_min):
                ds *= 0.5
                if ds < st.ds_min:
                    stop = "step_too_small"
                    break
                continue
            if st.locate and ds > st.event_ds and self._unresolved(last, new):
                # more than one event, or a test function too fast to rule one out, in this
                # step: the same step again, shorter (the events are then one per step)
                ds = max(0.5 * ds, st.event_ds)
                self.refined += 1
                continue
            if not self.lo <= new.lam <= self.hi:
                stop = "bounds"
                edge = self.lo if new.lam < self.lo else self.hi
                clipped = self._at_parameter(last, new, edge)
                if clipped is not None:
                    if st.locate:
                        _add_unique(events, self.events(last, clipped, len(points) - 1))
                    points.append(clipped)
                    arclength.append(arclength[-1] + float(np.linalg.norm(clipped.u - last.u)))
                break
            if st.locate:
                _add_unique(events, self.events(last, new, len(points) - 1))
            points.append(new)
            arclength.append(arclength[-1] + float(np.linalg.norm(new.u - last.u)))
            if len(points) > 3 and np.linalg.norm(new.u - first.u) < 0.5 * ds and arclength[-1] > 4 * ds:
                stop = "closed"  # back at the start: an isola or a closed loop
                break
            if new.iterations < st.fast_iters:
                ds = min(st.ds_max, ds * st.grow)
            elif new.iterations > st.fast_iters + 2:
                ds = max(st.ds_min, 0.5 * ds)
        return _assemble(points, events, arclength, parameter, period, stop, self.pmap.evaluations, self.refined)

    def _unresolved(self, a: _Point, b: _Point) -> bool:
        """Whether the step a -> b needs refining: its ends differ by more than one crossing,
        or a multiplier near the unit circle moves too far to exclude a crossing and back."""
        what = crossing(a.signature, b.signature)
        if what is None:
            return True
        if a.tangent[-1] * b.tangent[-1] < 0 and what != "plus":
            # the parameter turns but no real multiplier passes +1 (a fold must move one):
            # two turns, or a fold beside another crossing, within the step
            return True
        fa, fb = np.abs(a.multipliers) - 1.0, np.abs(b.multipliers) - 1.0
        near = np.minimum(np.abs(fa), np.abs(fb)) < self.st.mu_step
        return bool((near & (np.abs(fb - fa) > self.st.mu_step)).any())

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

    # -- events ------------------------------------------------------------------------
    def events(self, a: _Point, b: _Point, index: int) -> list[Bifurcation]:
        found: list[Bifurcation] = []
        sigma_b = float(a.tangent @ (b.u - a.u))
        if _stability_changed(a.signature, b.signature):
            found.extend(self._stability_events(a, b, index))
        elif a.tangent[-1] * b.tangent[-1] < 0:
            fold = self._locate_fold(a, b, sigma_b, index, through_one=False)
            if fold is not None:
                found.append(fold)
        if a.contacts is not None and b.contacts is not None:
            found.extend(self._contact_events(a, b, sigma_b, index))
        return found

    def _bracket(self, a: _Point, b: _Point, sigma_b: float, f: Callable[[_Point], float]
                 ) -> tuple[_Point, _Point, float, float] | None:
        """Illinois regula falsi on f along the arclength from a; (left, right, f_l, f_r) with
        the bracket in arclength below locate_tol, or None if a corrector fails."""
        lo, hi = 0.0, sigma_b
        f_lo, f_hi = f(a), f(b)
        p_lo, p_hi = a, b
        side = 0
        for _ in range(60):
            if abs(hi - lo) <= self.st.locate_tol:
                break
            s = hi - f_hi * (hi - lo) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (lo + hi)
            # keep the trial strictly inside, and bisect when regula falsi stalls
            margin = 0.05 * abs(hi - lo)
            if not (min(lo, hi) + margin < s < max(lo, hi) - margin):
                s = 0.5 * (lo + hi)
            w = (s - lo) / (hi - lo)
            point = self._along(a, s, (1 - w) * p_lo.u + w * p_hi.u)
            if point is None:
                return None
            fs = f(point)
            if fs == 0.0:
                return point, point, fs, fs
            if (fs > 0) == (f_lo > 0):
                lo, f_lo, p_lo = s, fs, point
                if side == -1:
                    f_hi *= 0.5
                side = -1
            else:
                hi, f_hi, p_hi = s, fs, point
                if side == 1:
                    f_lo *= 0.5
                side = 1
        return p_lo, p_hi, f_lo, f_hi

    def _stability_events(self, a: _Point, b: _Point, index: int, depth: int = 0) -> list[Bifurcation]:
        """The crossings of the unit circle between a and b, each located and typed from the
        signatures on the two sides of its bracket (so the type and the counts agree: a
        Neimark-Sacker moves 2, a fold, branch point or period doubling 1); a step holding
        more than one (at event_ds) is split at the located one and searched on both sides."""
        sa, sb = a.signature, b.signature
        if not _stability_changed(sa, sb) or depth > 8:
            return []
        what = crossing(sa, sb)
        sigma_b = float(a.tangent @ (b.u - a.u))
        k = min(sa[0], sb[0])  # by modulus, the (k+1)-th multiplier is one that crosses

        def modulus(p: _Point) -> float:
            return float(abs(p.multipliers[k]) - 1.0)

        def through(target: float, slot: int) -> Callable[[_Point], float]:
            # sign det(J - target I) times the distance of the nearest multiplier to target:
            # continuous, and linear in the crossing multiplier near the event
            return lambda p: float(p.signature[slot] * np.abs(p.multipliers - target).min())

        f = {"plus": through(1.0, 1), "minus": through(-1.0, 2)}.get(what or "", modulus)
        if not f(a) * f(b) < 0:
            f = modulus
        got = self._bracket(a, b, sigma_b, f) if f(a) * f(b) < 0 else None
        if got is None:
            # not located (a corrector failed inside the step, or no test function changes
            # sign): reported at the nearer end with the whole step as its tolerance
            return [self._typed(a, b, a, b, a if abs(f(a)) <= abs(f(b)) else b, index, abs(sigma_b), located=False)]
        left, right, _, _ = got
        at = left if abs(f(left)) <= abs(f(right)) else right
        width = float(abs(self._arc(a, right) - self._arc(a, left)))
        out = [self._typed(a, b, left, right, at, index, width, located=True)]
        if _stability_changed(left.signature, sa) and left is not a:
            out = self._stability_events(a, left, index, depth + 1) + out
        if _stability_changed(right.signature, sb) and right is not b:
            out += self._stability_events(right, b, index, depth + 1)
        return out

    def _typed(self, a: _Point, b: _Point, left: _Point, right: _Point, at: _Point, index: int, width: float,
               located: bool) -> Bifurcation:
        """The event between `left` and `right` (at `at`), typed by the change of signature
        across it and, for a double crossing, by its multiplier (a complex pair or real)."""
        sl, sr = left.signature, right.signature
        what = crossing(sl, sr)
        mult = at.multipliers
        if what == "plus":
            i = int(np.argmin(np.abs(mult - 1.0)))
        elif what == "minus":
            i = int(np.argmin(np.abs(mult + 1.0)))
        else:
            i = int(np.argmin(np.abs(np.abs(mult) - 1.0)))
        mu = complex(mult[i])
        pair = abs(mu.imag) > COMPLEX_TOL * abs(mu)
        evidence: dict[str, Any] = {"multiplier": [mu.real, mu.imag], "unstable_left": sl[0], "unstable_right": sr[0],
                                    "det_minus_left": sl[1], "det_minus_right": sr[1], "det_plus_left": sl[2],
                                    "det_plus_right": sr[2], "located": located}
        if not located:
            evidence["unstable_left"], evidence["unstable_right"] = a.signature[0], b.signature[0]
        turn = a.tangent[-1] * b.tangent[-1] < 0
        if what is None or what == "":
            # two events inside one located bracket (or none resolved): the multiplier decides,
            # the counts on both sides are reported as they are
            what = "double" if pair else ("minus" if mu.real < 0 else "plus")
            evidence["resolved"] = False
        if what == "double":
            if pair:
                kind = "neimark-sacker"
                evidence["angle"] = abs(math.atan2(mu.imag, mu.real))
            else:
                kind = "period-doubling" if mu.real < 0 else "branch-point"
                evidence["multiplicity"] = int((np.abs(mult - mu) < 1e-3).sum())
        elif what == "minus":
            kind = "period-doubling"
        elif turn:
            fold = self._locate_fold(a, b, float(a.tangent @ (b.u - a.u)), index, through_one=True) if located else None
            if fold is not None:
                fold.evidence.update({k: v for k, v in evidence.items() if k != "multiplier"})
                return fold
            kind = "fold"
        else:
            kind = "branch-point"
            evidence["multiplicity"] = int((np.abs(mult - mu) < 1e-3).sum())
        return self._bif(kind, at, width, index, evidence)

    def _locate_fold(self, a: _Point, b: _Point, sigma_b: float, index: int, through_one: bool) -> Bifurcation | None:
        def f(p: _Point) -> float:
            return float(p.tangent[-1])

        got = self._bracket(a, b, sigma_b, f)
        if got is None:
            return None
        left, right, _, _ = got
        at = left if abs(f(left)) <= abs(f(right)) else right
        width = float(abs(self._arc(a, right) - self._arc(a, left)))
        near_one = at.multipliers[np.argmin(np.abs(at.multipliers - 1.0))]
        evidence = {"multiplier": [float(near_one.real), float(near_one.imag)], "dlam_left": float(a.tangent[-1]),
                    "dlam_right": float(b.tangent[-1]), "stability_changes": through_one}
        return self._bif("fold", at, width, index, evidence)

    def _contact_events(self, a: _Point, b: _Point, sigma_b: float, index: int) -> list[Bifurcation]:
        ca, cb = a.contacts, b.contacts
        assert ca is not None and cb is not None
        if np.array_equal(ca.crossings, cb.crossings):
            if ca.word() == cb.word():
                return []
            kind = "contact-sequence"

            def same(p: _Point) -> float:
                return -1.0 if p.contacts is not None and p.contacts.word() == ca.word() else 1.0
        else:
            kind = "grazing"

            def same(p: _Point) -> float:
                return -1.0 if p.contacts is not None and np.array_equal(p.contacts.crossings, ca.crossings) else 1.0
        lo, hi = 0.0, sigma_b
        p_lo, p_hi = a, b
        while abs(hi - lo) > self.st.locate_tol:
            s = 0.5 * (lo + hi)
            point = self._along(a, s, 0.5 * (p_lo.u + p_hi.u))
            if point is None:
                return []
            if same(point) < 0:
                lo, p_lo = s, point
            else:
                hi, p_hi = s, point
        width = abs(hi - lo)
        evidence: dict[str, Any] = {}
        assert p_lo.contacts is not None and p_hi.contacts is not None
        if kind == "grazing":
            changed = np.argwhere(p_lo.contacts.crossings != p_hi.contacts.crossings)
            m, j = (int(changed[0, 0]), int(changed[0, 1])) if len(changed) else (0, 0)
            # the extremum that touches the level, on the side where it does not cross yet
            near = p_lo if p_lo.contacts.crossings[m, j] < p_hi.contacts.crossings[m, j] else p_hi
            assert near.contacts is not None
            evidence = {"mesh": m, "level": 1 if j == 0 else -1,
                        "crossings_left": int(p_lo.contacts.crossings[m, j]),
                        "crossings_right": int(p_hi.contacts.crossings[m, j]),
                        "extremum_distance": float(near.contacts.graze[m, j])}
            at = near
        else:
            at = p_hi
            evidence = {"sequence_left": [list(e) for e in p_lo.contacts.word()],
                        "sequence_right": [list(e) for e in p_hi.contacts.word()],
                        "mesh": next((m for m, (u, v) in enumerate(zip(p_lo.contacts.word(), p_hi.contacts.word()))
                                      if u != v), -1)}
        return [self._bif(kind, at, width, index, evidence)]

    def _arc(self, a: _Point, p: _Point) -> float:
        return float(a.tangent @ (p.u - a.u))

    def _bif(self, kind: str, at: _Point, width: float, index: int, evidence: dict[str, Any]) -> Bifurcation:
        evidence = dict(evidence, residual=at.residual)
        return Bifurcation(kind, at.lam, at.x.copy(), self.pmap.period, at.multipliers.copy(), width,
                           (index, index + 1), evidence, at.cycle.copy())


def _add_unique(events: list[Bifurcation], found: list[Bifurcation]) -> None:
    """Append the events not located already (an event at a step's end is seen from both
    steps; one row per event)."""
    for bif in found:
        if not any(bif.same_as(e) for e in events):
            events.append(bif)


def _assemble(points: list[_Point], events: list[Bifurcation], arclength: list[float], parameter: tuple[str, ...],
              period: int, stop: str, evaluations: int, refined: int = 0) -> Branch:
    meshes = len(points[0].x) // 2
    empty = np.full(meshes, np.nan)
    return Branch(
        parameter=parameter,
        period=period,
        values=np.array([p.lam for p in points]),
        states=np.array([p.x for p in points]),
        cycles=np.array([p.cycle for p in points]),
        multipliers=np.array([p.multipliers for p in points]),
        residual=np.array([p.residual for p in points]),
        arclength=np.array(arclength),
        iterations=np.array([p.iterations for p in points]),
        tangents=np.array([p.tangent for p in points]),
        x_min=np.array([p.contacts.x_min if p.contacts else empty for p in points]),
        x_max=np.array([p.contacts.x_max if p.contacts else empty for p in points]),
        crossings=np.array([p.contacts.crossings if p.contacts else np.zeros((meshes, 2), int) for p in points]),
        bifurcations=tuple(events),
        stop=stop,
        evaluations=evaluations,
        refined=refined,
    )


def _settings_and_cfg(settings: dict[str, object]) -> tuple[Settings, Integration]:
    names = set(Settings.__dataclass_fields__)
    st = Settings(**{k: v for k, v in settings.items() if k in names})  # type: ignore[arg-type]
    cfg = Integration(**{k: v for k, v in settings.items() if k not in names})  # type: ignore[arg-type]
    return st, cfg


SETTLE_PERIODS = (100, 300)  # periods of the map iterated before Newton is tried again (see _first_point)


def _shorter_period(pm: _PeriodMap, point: _Point) -> int:
    """The least proper divisor q of the period with P^q(x) = x (to 1e-6 relative), or 0."""
    scale = max(1.0, float(np.abs(point.x).max()))
    for q in range(1, pm.period):
        if pm.period % q == 0 and np.abs(point.cycle[q] - point.x).max() <= 1e-6 * scale:
            return q
    return 0


def _first_point(tracer: _Tracer, x0: np.ndarray, lam0: float) -> _Point:
    """The orbit Newton finds from x0 at lam0; failing that, from x0 carried on by the map
    itself for 100, then 300 more periods (a state in the basin of a stable orbit but far
    from it, where Newton's first step overshoots: the map brings it close). A FieldError at
    x0 says what each try found."""
    pm = tracer.pmap
    row = np.zeros(pm.d + 1)
    row[-1] = 1.0
    x, tried, settled = x0, [], 0
    for more in (0, *SETTLE_PERIODS):
        if more:
            images = pm.image(x, lam0, periods=more * pm.period)
            if not np.isfinite(images[-1]).all():
                tried.append(f"the map from the state left the divergence bound {pm.cfg.bound:g} within "
                             f"{settled + more} periods")
                break
            x, settled = images[-1], settled + more
        point = tracer.correct(np.append(pm.basis @ x, lam0), row, lam0)
        how = "from the state" if not settled else f"after {settled} periods of the map"
        if point is not None:
            shorter = _shorter_period(pm, point)
            if not shorter:
                return point
            # the map settled on (or Newton went to) an orbit of a divisor of the period: it
            # is not the period-p orbit asked for, and continuing it as one is degenerate
            tried.append(f"Newton {how}: found a period-{shorter} orbit, not a period-{pm.period} one")
            break  # the map has settled there: more periods bring it back to the same orbit
        tried.append(f"Newton {how}: {tracer.failure}")
    raise FieldError("x0", f"no period-{pm.period} orbit found by Newton from this state at "
                     f"{'/'.join(pm.targets)} = {lam0:g}: " + "; ".join(tried))


def continue_orbit(params: Params, x0: np.ndarray, period: int, parameter: str | Sequence[str],
                   bounds: tuple[float, float], *, direction: int = 1, **settings: object) -> Branch:
    """Continue the period-`period` orbit through (or near) x0 at `params` in `parameter`
    (a Params field or an alias: eps, F, zeta, D, mu) within `bounds`, starting towards
    increasing (direction +1) or decreasing (-1) parameter. Settings: the fields of
    `Settings` and of `Integration` (the step grid, event location, the divergence bound)."""
    targets = targets_of(parameter)
    st, cfg = _settings_and_cfg(dict(settings))
    x0 = check_states(params, x0)[0]
    if not (isinstance(period, (int, np.integer)) and not isinstance(period, bool) and period >= 1):
        raise FieldError("period", f"must be an integer >= 1, got {period!r}")
    if direction not in (1, -1):
        raise FieldError("direction", f"must be 1 or -1, got {direction!r}")
    lam0 = float(getattr(params, targets[0]))
    if any(getattr(params, t) != lam0 for t in targets):
        raise FieldError("parameter", f"{', '.join(targets)} must be equal at the start to be continued together")
    lo, hi = float(min(bounds)), float(max(bounds))
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= lam0 <= hi):
        raise FieldError("bounds", f"must be finite and contain the start value {lam0:g}, got {tuple(bounds)}")
    tracer = _Tracer(_PeriodMap(params, targets, int(period), cfg), st, (lo, hi))
    first = _first_point(tracer, x0, lam0)
    return tracer.run(first, direction, targets, int(period))


def _critical_direction(jac: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """The unit eigenvector of the multiplier -1. A double one (the planets' symmetry: two
    modes cross together) has a plane of them, in which eig's choice depends on round-off;
    there the projection of a fixed direction (planet 1's sun-mesh coordinate) is taken, so
    that runs with other steps switch onto the same doubled branch."""
    w, v = np.linalg.eig(jac)
    k = int(np.argmin(np.abs(w + 1.0)))
    near = np.abs(w - w[k]) < 1e-3
    vec = np.real(v[:, k])
    if near.sum() >= 2:
        plane = np.linalg.qr(np.real(v[:, near]))[0]
        ref = basis[:, 0] / np.linalg.norm(basis[:, 0])  # z-coordinates of x_s1's direction
        proj = plane @ (plane.T @ ref)
        if np.linalg.norm(proj) > 1e-3:
            vec = proj
    return vec / np.linalg.norm(vec)


def switch_period_doubling(params: Params, bif: Bifurcation, parameter: str | Sequence[str],
                           bounds: tuple[float, float], *, amplitude: float = 1e-2,
                           **settings: object) -> Branch:
    """The branch of doubled orbits (period 2p) born at a located period doubling: the
    predictor leaves the bifurcation along the eigenvector of the multiplier -1, the
    corrector fixes that component (amplitude) and frees the parameter, and the branch is
    continued away from the bifurcation. A corrected point that is not a genuinely doubled
    orbit (P^p(x) = x to 1e3 times the Newton tolerance) is refused. Both signs at
    `amplitude`, then at amplitude / 10 (a doubled branch that turns back close to the
    bifurcation); a FieldError at `bifurcation` says what each try found."""
    if bif.kind != "period-doubling":
        raise FieldError("bifurcation", f"branch switching needs a period-doubling point, got {bif.kind}")
    targets = targets_of(parameter)
    st, cfg = _settings_and_cfg(dict(settings))
    at = params.replace(**{t: bif.value for t in targets})
    single = _PeriodMap(at, targets, bif.period, cfg)
    x, _, jac, _, _ = single.linearised(single.basis @ bif.state, bif.value, st.fd_step)
    vec = _critical_direction(jac, single.basis)
    tracer = _Tracer(_PeriodMap(at, targets, 2 * bif.period, cfg), st, bounds)
    z_star = single.basis @ bif.state
    row = np.append(vec, 0.0)
    tried = []
    for amp in (amplitude, 0.1 * amplitude):
        for sign in (1.0, -1.0):
            guess = np.append(z_star + sign * amp * vec, bif.value)
            point = tracer.correct(guess, row, float(row @ np.append(z_star, 0.0)) + sign * amp)
            what = f"{'+' if sign > 0 else '-'}{amp:g}"
            if point is None:
                tried.append(f"{what}: {tracer.failure}")
                continue
            half = single.image(point.x, point.lam)[-1]
            if np.abs(half - point.x).max() / max(1.0, np.abs(point.x).max()) < 1e3 * st.newton_tol:
                tried.append(f"{what}: Newton went back to the period-{bif.period} orbit")
                continue
            if not tracer.lo <= point.lam <= tracer.hi:
                tried.append(f"{what}: the doubled orbit lies at {'/'.join(targets)} = {point.lam:g}, outside the bounds")
                continue
            point = tracer.orient(point, sign * row)
            direction = 1 if point.tangent[-1] >= 0 else -1
            return tracer.run(point, direction, targets, 2 * bif.period)
    raise FieldError("bifurcation", f"no period-{2 * bif.period} orbit found near {'/'.join(targets)} = "
                     f"{bif.value:g} along the multiplier -1's eigenvector (amplitude: outcome) "
                     + "; ".join(tried))


# -- two-parameter curves -----------------------------------------------------------------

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


def continue_curve(params: Params, bif: Bifurcation, parameter: str | Sequence[str], second: str | Sequence[str],
                   bounds: tuple[float, float], bounds2: tuple[float, float], *, ds: float = 0.01,
                   ds_min: float = 1e-5, ds_max: float = 0.05, max_points: int = 200, newton_tol: float = 1e-10,
                   fd_step: float = 1e-6, **settings: object) -> Curve:
    """Continue a located fold, branch point, period doubling or grazing `bif` of a branch in
    `parameter` (which `params` was continued in) together with `second`, both ways from it,
    within `bounds` x `bounds2`. The unknowns are (z, lam, lam2); the equations G = 0, the
    defining condition (a bordered test function of J -+ I, or the extremum minus the level)
    and the pseudo-arclength row; the condition's gradient by central differences."""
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
    maps: dict[float, _PeriodMap] = {}

    def pmap(l2: float) -> _PeriodMap:
        pm = maps.get(l2)
        if pm is None:
            pm = _PeriodMap(params.replace(**{t: float(l2) for t in t2}), t1, bif.period, cfg)
            if maps:
                ref = next(iter(maps.values()))
                pm._monodromy, pm._images, pm._dense = ref._monodromy, ref._images, ref._dense
            if len(maps) > 64:
                maps.clear()
            maps[l2] = pm
        return pm

    base = pmap(lam2)
    d = base.d
    _, _, jac0, _, _ = base.linearised(base.basis @ bif.state, bif.value, fd_step)
    cond = _Condition(bif.kind, jac0, bif.evidence, params.n_planets)

    def system(w: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, np.ndarray] | None:
        """(F, its Jacobian in (z, lam, lam2) less the arclength row, residual, x, multipliers)."""
        z, l1, l2 = w[:d], float(w[d]), float(w[d + 1])
        try:
            pm = pmap(l2)
            x, y, jac, g1, ok = pm.linearised(z, l1, fd_step)
            if not ok:
                return None
            h2 = fd_step * max(1.0, abs(l2))
            g2 = pm.basis @ (pmap(l2 + h2).image(x, l1)[-1] - pmap(l2 - h2).image(x, l1)[-1]) / (2 * h2)
            c0 = cond(pm, x, l1, jac)
            grad = np.empty(d + 2)
            for j in range(d + 2):
                h = fd_step * (1.0 if j < d else max(1.0, abs(w[j])))
                vals = []
                for sgn in (1.0, -1.0):
                    wj = w.copy()
                    wj[j] += sgn * h
                    pj = pmap(float(wj[d + 1]))
                    xj, _, jj, _, okj = pj.linearised(wj[:d], float(wj[d]), fd_step) if bif.kind != "grazing" else (
                        pj.basis.T @ wj[:d], None, jac, None, True)
                    if not okj:
                        return None
                    vals.append(cond(pj, xj, float(wj[d]), jj))
                grad[j] = (vals[0] - vals[1]) / (2 * h)
        except FieldError:
            return None
        f = np.append(pm.basis @ (y - x), c0)
        a = np.zeros((d + 1, d + 2))
        a[:d, :d] = jac - np.eye(d)
        a[:d, d], a[:d, d + 1] = g1, g2
        a[d] = grad
        res = float(np.abs(y - x).max() / max(1.0, np.abs(x).max()))
        lam = np.linalg.eigvals(jac)
        return f, a, res, x, lam[np.argsort(-np.abs(lam), kind="stable")]

    def correct(w: np.ndarray, row: np.ndarray, target: float) -> tuple | None:
        history: list[float] = []
        for it in range(9):
            s = system(w)
            if s is None:
                return None
            f, a, res, x, mult = s
            c = float(row @ w - target)
            if res <= newton_tol and abs(f[-1]) <= 1e-9 and abs(c) <= 1e-9:
                full = np.vstack([a, row])
                rhs = np.zeros(d + 2)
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

    row2 = np.zeros(d + 2)
    row2[d + 1] = 1.0
    first = correct(np.concatenate([base.basis @ bif.state, [bif.value, lam2]]), row2, lam2)
    if first is None:
        raise FieldError("bifurcation", f"the {bif.kind} condition has no solution near {'/'.join(t1)} = "
                         f"{bif.value:g}, {'/'.join(t2)} = {lam2:g}")

    def inside(w: np.ndarray) -> bool:
        return bool(box[0][0] <= w[d] <= box[0][1] and box[1][0] <= w[d + 1] <= box[1][1])

    halves = []
    for sign in (1.0, -1.0):
        pts = [first]
        tangent = sign * first[1]
        step, why = ds, "max_points"
        while len(pts) < max_points:
            w0 = pts[-1][0]
            got = correct(w0 + step * tangent, tangent, float(tangent @ w0) + step)
            if got is None:
                step *= 0.5
                if step < ds_min:
                    why = "step_too_small"
                    break
                continue
            if got[1] @ tangent < 0:
                got = (got[0], -got[1], *got[2:])
            if not inside(got[0]):
                why = "bounds"
                break
            pts.append(got)
            tangent = got[1]
            if got[6] < 3:
                step = min(ds_max, step * 1.5)
        halves.append((pts, why))
    ordered = halves[1][0][::-1] + halves[0][0][1:]
    return Curve(kind=bif.kind, parameters=(t1, t2), period=bif.period,
                 values=np.array([[p[0][d], p[0][d + 1]] for p in ordered]),
                 states=np.array([p[3] for p in ordered]), multipliers=np.array([p[4] for p in ordered]),
                 residual=np.array([p[2] for p in ordered]), condition=np.array([p[5] for p in ordered]),
                 start=len(halves[1][0]) - 1, stop=(halves[1][1], halves[0][1]))
