"""Which attractor at the next scan value continues one at this value.

Periodic attractors are continued by Newton: the orbit's full state at this value seeds
`pgtcore.shoot` at the next value with the same period; the continued orbit is matched
against the next value's catalogue (same cycle within PERIODIC_TOL). Where it is not found
the reason is kept: Newton diverged, the continued orbit lost stability (its leading
multiplier gives the type), or it is stable but no initial value of the grid reaches it.
Chaotic and quasi-periodic attractors continue the nearest cloud of the same class (chamfer
distance within BRANCH_TOL * s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import pgtcore

from .catalogue import Attractor
from .matching import canonical, chamfer, same_orbit

BRANCH_TOL = 0.25  # clouds: chamfer distance / max(1, |P|)
LEADING_TOL = 0.8  # a stable orbit's leading multiplier must be at least this close to the circle to name a type


@dataclass
class Continuation:
    successor: int | None  # label at the next value carrying the same response, None if it ends
    method: str  # "newton" | "overlap"
    type: str = ""  # why it ends: period-doubling, fold, neimark-sacker, grazing, or "" (not known)
    detail: str = ""
    multiplier: complex = complex("nan")  # the leading multiplier the type was read from


def continue_orbit(att: Attractor, params_next: pgtcore.Params, settings: dict) -> pgtcore.Orbit | None:
    """Newton at the next scan value from the attractor's own state (None if it has none)."""
    if att.motion != pgtcore.Motion.PERIODIC or att.state is None or not np.isfinite(att.state).all():
        return None
    keys = ("steps_per_period", "steps_per_natural_period", "newton_tol", "event_location", "bound")
    return pgtcore.shoot(params_next, att.state[None, :], att.period,
                         **{k: settings[k] for k in keys if k in settings}, newton_iters=20)


def _leading(mult: np.ndarray) -> complex | None:
    mult = np.asarray(mult)
    mult = mult[np.isfinite(mult)]
    if not mult.size:
        return None
    return complex(mult[np.argmax(np.abs(mult))])


def bifurcation_type(before: np.ndarray, after: np.ndarray | None = None, grazing: bool = False) -> tuple[str, complex]:
    """The type of a lost periodic orbit from its leading Floquet multiplier: after the
    change if the continued orbit is known and unstable, else before it (only if it was
    already within LEADING_TOL of the unit circle). Real and negative: period doubling
    (through -1); real and positive: fold (+1); a complex pair: Neimark-Sacker. A grazing
    orbit with no such multiplier: grazing (non-smooth)."""
    m = _leading(after) if after is not None else None
    if m is None or abs(m) < 1.0:
        m = _leading(before)
        if m is None or abs(m) < LEADING_TOL:
            return ("grazing" if grazing else ""), (m if m is not None else complex("nan"))
    if abs(m.imag) > 1e-9 * max(1.0, abs(m)):
        return "neimark-sacker", m
    return ("period-doubling" if m.real < 0 else "fold"), m


def match_continuations(current: list[Attractor], following: list[Attractor],
                        orbits: dict[int, pgtcore.Orbit | None], poincare_index: list[int]) -> dict[int, Continuation]:
    """Continuation of every attractor of `current` into `following` (labels)."""
    out: dict[int, Continuation] = {}
    claims: dict[int, tuple[float, int]] = {}
    for att in current:
        if att.motion == pgtcore.Motion.PERIODIC:
            orbit = orbits.get(att.label)
            if orbit is None or not orbit.converged:
                kind, m = bifurcation_type(att.multipliers, None, att.grazing)
                out[att.label] = Continuation(None, "newton", kind, "Newton from the orbit did not converge at the next value", m)
                continue
            pts = canonical(orbit.cycle[:, poincare_index], att.period)
            match = next((b for b in following if b.motion == pgtcore.Motion.PERIODIC and b.period == att.period
                          and same_orbit(b.points, pts)), None)
            if match is not None:
                out[att.label] = Continuation(match.label, "newton")
                claims.setdefault(match.label, (0.0, att.label))
            elif not orbit.stable:
                kind, m = bifurcation_type(att.multipliers, orbit.multipliers, att.grazing)
                out[att.label] = Continuation(None, "newton", kind,
                                              f"the continued orbit is unstable (|mu| = {orbit.spectral_radius:.4f})", m)
            else:
                out[att.label] = Continuation(None, "newton", "", "the continued orbit is stable but no initial value "
                                              "of the grid reaches it")
            continue
        best, dist = None, np.inf
        for b in following:
            if b.motion != att.motion:
                continue
            scale = max(1.0, float(np.abs(att.points).max()), float(np.abs(b.points).max()))
            d = chamfer(att.points, b.points) / scale
            if d < dist:
                best, dist = b, d
        if best is not None and dist <= BRANCH_TOL:
            previous = claims.get(best.label)
            if previous is None or dist < previous[0]:
                if previous is not None:
                    out[previous[1]] = Continuation(None, "overlap", "", "a closer attractor continues into the same set")
                claims[best.label] = (dist, att.label)
                out[att.label] = Continuation(best.label, "overlap")
                continue
        out[att.label] = Continuation(None, "overlap", "", "no set of the same class overlaps at the next value")
    return out
