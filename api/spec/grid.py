"""Initial values on a grid (`grid:`): two state coordinates of planet 1, the others fixed."""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from ..vocabulary import STATE_COORDS
from .common import _bounded, _Strict


class AxisSpec(_Strict):
    coord: Literal["x_s", "v_s", "x_r", "v_r"] = Field(description="state coordinate of planet 1 on this axis: "
                                                        "x_s/v_s sun-mesh deflection/velocity, x_r/v_r ring mesh")
    start: float = Field(default=-3.0, description="first grid value (units of D0)")
    stop: float = Field(default=3.0, description="last grid value")
    num: int = Field(default=60, ge=1, le=100_000, description="grid points on this axis")

    @field_validator("start", "stop")
    @classmethod
    def _finite(cls, v: float) -> float:
        if not np.isfinite(v):
            raise ValueError("must be finite")
        return _bounded(v)

    def array(self) -> np.ndarray:
        return np.linspace(self.start, self.stop, self.num)


class GridSpec(_Strict):
    """Initial values: two state coordinates of planet 1 on a grid; the others fixed.
    `planets: all` gives every planet the same values (Sect. 4.2), `first` perturbs planet 1
    physically (its ring coordinates move opposite to its sun coordinates)."""

    x: AxisSpec = Field(description="first axis of the basin maps", examples=[{"coord": "x_s", "num": 40}])
    y: AxisSpec = Field(description="second axis", examples=[{"coord": "v_s", "num": 40}])
    planets: Literal["all", "first"] = Field(default="all", description="all: every planet takes the grid values; "
                                             "first: only planet 1 is perturbed")
    fixed: dict[str, float] = Field(default_factory=lambda: {"x_r": 0.0, "v_r": 0.0},
                                    description="values of the two state coordinates not on the grid")

    @model_validator(mode="after")
    def _coords(self) -> "GridSpec":
        if self.x.coord == self.y.coord:
            raise ValueError("x and y must be different coordinates")
        for name, value in self.fixed.items():
            if name not in STATE_COORDS:
                raise ValueError(f"fixed: unknown coordinate {name!r}, expected one of {STATE_COORDS}")
            if name in (self.x.coord, self.y.coord):
                raise ValueError(f"fixed: {name} is a grid axis")
            if not np.isfinite(value):
                raise ValueError(f"fixed: {name} must be finite")
            _bounded(value, f"fixed: {name} =")
        return self

    def values_of(self, coord: str) -> float:
        return float(self.fixed.get(coord, 0.0))

    has_map: ClassVar[bool] = True  # its cells form a map over (x, y): basin images

    def layout(self) -> tuple[int, int]:
        """The store's (x, y) sizes: the grid's two axes."""
        return (self.x.num, self.y.num)

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        return self.x.array(), self.y.array()
