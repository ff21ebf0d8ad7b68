"""Continuation of periodic orbits after the grid (`orbit_continuation:`): where branches start,
their steps, and two-parameter curves."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from ..vocabulary import STATE_COORDS
from .common import _bounded_or_field, _Strict, field_error

CURVE_KINDS = ("fold", "branch-point", "period-doubling", "grazing")


class BranchStartSpec(_Strict):
    """Where one continued branch starts: the period-`period` orbit at the scan value `at`,
    from a given planet-1 state (every planet alike) by Newton, or without `state` from the
    study's own grid: the first stored periodic cell of that period at the nearest scan value."""

    at: float = Field(description="the scan value the branch starts at (inside the scan's range)")
    period: int = Field(default=1, ge=1, le=64, description="the orbit's period in excitation periods")
    state: dict[str, float] | None = Field(default=None, description="a state to start Newton from: x_s, v_s, x_r, "
                                           "v_r of every planet (default 0); none: a stored periodic cell",
                                           examples=[{"x_s": 1.05, "v_s": 0.0}])
    direction: Literal["both", "up", "down"] = Field(default="both", description="continue towards larger, "
                                                     "smaller or both parameter values")

    @model_validator(mode="after")
    def _state(self) -> "BranchStartSpec":
        _bounded_or_field("BranchStartSpec", "at", self.at)
        for name, value in (self.state or {}).items():
            if name not in STATE_COORDS:
                raise field_error("BranchStartSpec", ("state",), f"{name!r} is not one of {STATE_COORDS}", name)
            _bounded_or_field("BranchStartSpec", "state", value)
        return self


class CurveSpec(_Strict):
    """A two-parameter curve through every located point of one kind on the branches."""

    kind: Literal["fold", "branch-point", "period-doubling", "grazing"] = Field(description="the kind of point")
    second: str = Field(max_length=16, description="the second parameter (a real field of params or an alias)")
    start: float = Field(description="the second parameter's range: one end")
    stop: float = Field(description="the other end")
    max_points: int = Field(default=100, ge=2, le=2000, description="points per curve and direction")
    max_curves: int = Field(default=4, ge=1, le=32, description="located points continued at most")

    @model_validator(mode="after")
    def _range(self) -> "CurveSpec":
        for name in ("start", "stop"):
            _bounded_or_field("CurveSpec", name, getattr(self, name))
        return self


class OrbitContinuationSpec(_Strict):
    """Continuation of periodic orbits in the scan parameter over the scan's range
    (pseudo-arclength through folds, stable and unstable points, Floquet multipliers,
    bifurcations located and typed; docs/model.md, "Continuation"), after the grid study.
    Not `mode: continuation`, which only seeds each scan value from the previous one."""

    starts: list[BranchStartSpec] = Field(min_length=1, max_length=16, description="where branches start")
    ds: float = Field(default=0.01, gt=0, le=1, description="first arclength step in (state, parameter)")
    ds_max: float = Field(default=0.05, gt=0, le=10, description="largest arclength step")
    max_points: int = Field(default=500, ge=2, le=5000, description="points per branch and direction")
    switch: bool = Field(default=True, description="switch onto the doubled branch at every period doubling")
    max_branches: int = Field(default=16, ge=1, le=64, description="branches at most, doubled ones included")
    curves: list[CurveSpec] = Field(default_factory=list, max_length=8, description="two-parameter curves")

    @model_validator(mode="after")
    def _steps(self) -> "OrbitContinuationSpec":
        if self.ds > self.ds_max:
            raise field_error("OrbitContinuationSpec", ("ds",), f"must be <= ds_max ({self.ds_max})", self.ds)
        return self
