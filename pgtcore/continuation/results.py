"""What a continuation returns: the located bifurcations and the continued branch."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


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


def _add_unique(events: list[Bifurcation], found: list[Bifurcation]) -> None:
    """Append the events not located already (an event at a step's end is seen from both
    steps; one row per event)."""
    for bif in found:
        if not any(bif.same_as(e) for e in events):
            events.append(bif)
