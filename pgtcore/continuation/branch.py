"""Following one branch by pseudo-arclength: the step control with event-driven refinement, the
first point, and `continue_orbit`."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Sequence

import numpy as np

from ..errors import FieldError
from ..params import Params
from ..states import check_states
from .corrector import _Point
from .events import _Locator
from .parameters import targets_of
from .period_map import _PeriodMap
from .results import Bifurcation, Branch, _add_unique
from .settings import _settings_and_cfg
from .signatures import crossing


# told after every point a branch or curve accepts: (points so far, the parameter's value)
OnPoint = Callable[[int, float], None]


class _Tracer(_Locator):
    """One branch's corrector, events and step control."""

    def run(self, first: _Point, direction: int, parameter: tuple[str, ...], period: int,
            on_point: OnPoint | None = None) -> Branch:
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
                    if on_point is not None:
                        on_point(len(points), float(clipped.lam))
                break
            if st.locate:
                _add_unique(events, self.events(last, new, len(points) - 1))
            points.append(new)
            arclength.append(arclength[-1] + float(np.linalg.norm(new.u - last.u)))
            if on_point is not None:
                on_point(len(points), float(new.lam))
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
                   bounds: tuple[float, float], *, direction: int = 1, on_point: OnPoint | None = None,
                   **settings: object) -> Branch:
    """Continue the period-`period` orbit through (or near) x0 at `params` in `parameter`
    (a Params field or an alias: eps, F, zeta, D, mu) within `bounds`, starting towards
    increasing (direction +1) or decreasing (-1) parameter. Settings: the fields of
    `Settings` and of `Integration` (the step grid, event location, the divergence bound).
    `on_point(points, value)` is told after every point the branch accepts (progress only)."""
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
    return tracer.run(first, direction, targets, int(period), on_point)
