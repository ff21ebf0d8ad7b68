"""Branch switching at a period doubling: the branch of doubled orbits born there."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import FieldError
from ..params import Params
from .branch import OnPoint, _Tracer
from .parameters import targets_of
from .period_map import _PeriodMap
from .results import Bifurcation, Branch
from .settings import _settings_and_cfg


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
                           on_point: OnPoint | None = None, **settings: object) -> Branch:
    """The branch of doubled orbits (period 2p) born at a located period doubling: the
    predictor leaves the bifurcation along the eigenvector of the multiplier -1, the
    corrector fixes that component (amplitude) and frees the parameter, and the branch is
    continued away from the bifurcation. A corrected point that is not a genuinely doubled
    orbit (P^p(x) = x to 1e3 times the Newton tolerance) is refused. Both signs at
    `amplitude`, then at amplitude / 10 (a doubled branch that turns back close to the
    bifurcation); a FieldError at `bifurcation` says what each try found. `on_point` as in
    `continue_orbit`."""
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
            return tracer.run(point, direction, targets, 2 * bif.period, on_point)
    raise FieldError("bifurcation", f"no period-{2 * bif.period} orbit found near {'/'.join(targets)} = "
                     f"{bif.value:g} along the multiplier -1's eigenvector (amplitude: outcome) "
                     + "; ".join(tried))
