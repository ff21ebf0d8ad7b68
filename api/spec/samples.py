"""Initial values drawn at random or read from a table (`samples:`), for basin stability."""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from ..vocabulary import STATE_COORDS
from .common import MAX_MAGNITUDE, _At, _bounded_at, _is_state_coord, _Strict, field_error

SAMPLERS = ("uniform", "gaussian", "sobol", "lhs", "table")
MAX_SAMPLES = 10_000_000  # a budget beyond this is a typo, not a study
MAX_TABLE_ROWS = 20_000  # rows given inline (a spec is at most MAX_SPEC_BYTES anyway)


def is_sample_coord(name: str) -> bool:
    """x_s/v_s/x_r/v_r (a coordinate of every planet) or x_s1, v_r2, ... (one planet's)."""
    return name in STATE_COORDS or _is_state_coord(name)


class SampleSpec(_Strict):
    """Initial values drawn at random (or read from a table) in any subspace of the 4N-dimensional
    state, for basin stability: the share of initial values that reach each attractor, with its
    standard error. Sample i is a function of (seed, i) alone, so the same spec gives the same
    samples on any cluster, and a study extended by more rounds never redraws the first ones.

    `coords` names the sampled coordinates: `x_s1`, `v_r2` (one planet's), or `x_s`, `v_s`, `x_r`,
    `v_r` (every planet's: one value for all planets with `planets: all`, an independent draw per
    planet with `planets: independent`). The other coordinates take `fixed` values (same names;
    default 0). Every state is projected onto the kinematic constraint x_s,i + x_r,i = x_s,j + x_r,j
    (docs/campaign.md says how); table rows must satisfy it.

    Size: `n` samples, or `target_error` with `max_samples`: rounds of `round_size` samples are
    added until every fraction's standard error sqrt(S (1 - S) / N) is below the target, or the
    budget is spent."""

    sampler: Literal["uniform", "gaussian", "sobol", "lhs", "table"] = Field(
        default="uniform", description="uniform: independent uniform draws in `bounds`; gaussian: normal around "
        "`mean` with `std`; sobol: scrambled Sobol' points in `bounds`; lhs: a Latin hypercube per round in `bounds`; "
        "table: the states of `rows`")
    coords: list[str] = Field(description="the sampled state coordinates: x_s, v_s, x_r, v_r (every planet) or x_s1, "
                              "v_r2, ... (one planet's)", examples=[["x_s", "v_s"]], min_length=1, max_length=64)
    bounds: dict[str, list[float]] | None = Field(default=None, description="uniform/sobol/lhs: [low, high] of every "
                                                  "coordinate in coords", examples=[{"x_s": [-3, 3], "v_s": [-3, 3]}])
    mean: dict[str, float] | None = Field(default=None, description="gaussian: the centre of every coordinate")
    std: dict[str, float] | None = Field(default=None, description="gaussian: the standard deviation of every coordinate")
    rows: list[list[float]] | None = Field(default=None, description="table: one row of values of coords per sample",
                                           max_length=MAX_TABLE_ROWS)
    fixed: dict[str, float] = Field(default_factory=dict, description="values of the coordinates that are not sampled "
                                    "(x_r, v_r1, ...; default 0)")
    planets: Literal["all", "independent"] = Field(default="all", description="what x_s/v_s/x_r/v_r in coords mean: "
                                                   "all: one value for every planet; independent: one draw per planet")
    seed: int = Field(default=0, ge=0, le=2**63 - 1, description="the random seed: sample i depends on (seed, i) only")
    n: int | None = Field(default=None, ge=1, le=MAX_SAMPLES, description="the number of samples (or target_error)")
    target_error: float | None = Field(default=None, gt=0, lt=0.5, description="stop adding samples at a scan value "
                                       "once every basin fraction's standard error is below this")
    max_samples: int | None = Field(default=None, ge=1, le=MAX_SAMPLES, description="with target_error: the budget "
                                    "(samples per scan value at most)")
    round_size: int = Field(default=256, ge=1, le=1_000_000, description="samples added per round (a multiple of "
                            "store.chunk_x; a power of 2 for sobol); lhs: the size of each Latin hypercube")

    @model_validator(mode="after")
    def _consistent(self) -> "SampleSpec":
        try:
            return self._check()
        except _At as err:  # at its field, not at the model
            raise field_error("SampleSpec", (err.field,), err.message, getattr(self, err.field)) from None

    def _check(self) -> "SampleSpec":
        if len(set(self.coords)) != len(self.coords):
            raise _At("coords", "coordinates must be distinct")
        for name in self.coords:
            if not is_sample_coord(name):
                raise _At("coords", f"{name!r} is not a state coordinate like x_s, v_s1, x_r2")
        for name in self.coords:  # x_s and x_s1 would set planet 1's x_s twice
            if name in STATE_COORDS and any(c != name and c[:3] == name for c in self.coords):
                raise _At("coords", f"{name} (every planet) and a single planet's {name} both given")
        for name, value in self.fixed.items():
            if not is_sample_coord(name):
                raise _At("fixed", f"{name!r} is not a state coordinate")
            if name in self.coords:
                raise _At("fixed", f"{name} is sampled")
            _bounded_at("fixed", value, f"{name} =")
        generated = self.sampler != "table"
        if self.sampler in ("uniform", "sobol", "lhs"):
            if self.bounds is None:
                raise _At("bounds", f"required by the {self.sampler} sampler ([low, high] per coordinate)")
            _same_keys(self.bounds, self.coords, "bounds")
            for name, b in self.bounds.items():
                if len(b) != 2 or not b[0] < b[1]:
                    raise _At("bounds", f"{name} must be [low, high] with low < high")
                _bounded_at("bounds", b[0], f"{name}")
                _bounded_at("bounds", b[1], f"{name}")
        elif self.bounds is not None:
            raise _At("bounds", f"not used by the {self.sampler} sampler")
        if self.sampler == "gaussian":
            if self.mean is None or self.std is None:
                raise _At("mean", "the gaussian sampler needs mean and std per coordinate")
            _same_keys(self.mean, self.coords, "mean")
            _same_keys(self.std, self.coords, "std")
            for name in self.coords:
                _bounded_at("mean", self.mean[name], f"{name}")
                if not 0 < self.std[name] <= MAX_MAGNITUDE:
                    raise _At("std", f"{name} must be > 0")
        elif self.mean is not None or self.std is not None:
            raise _At("mean", f"not used by the {self.sampler} sampler")
        if self.sampler == "table":
            if not self.rows:
                raise _At("rows", "the table sampler needs at least one row")
            for i, row in enumerate(self.rows):
                if len(row) != len(self.coords):
                    raise _At("rows", f"row {i} has {len(row)} values, coords has {len(self.coords)}")
                for v in row:
                    _bounded_at("rows", v, f"row {i} value")
        elif self.rows is not None:
            raise _At("rows", f"only the table sampler reads rows, not {self.sampler}")
        if self.sampler == "sobol" and self.round_size & (self.round_size - 1):
            raise _At("round_size", "must be a power of 2 for sobol (Sobol' points are balanced in base-2 blocks)")
        if self.n is not None and self.target_error is not None:
            raise _At("n", "give either n (a sample count) or target_error (with max_samples), not both")
        if self.n is None and self.target_error is None and generated:  # a table defaults to all its rows
            raise _At("n", "give n (a sample count) or target_error (with max_samples)")
        if self.target_error is not None and self.max_samples is None:
            raise _At("max_samples", "required with target_error (the budget per scan value)")
        if self.target_error is None and self.max_samples is not None:
            raise _At("max_samples", "only with target_error (n is the sample count)")
        if not generated and self.capacity > len(self.rows or ()):
            raise _At("n", f"the table has {len(self.rows or ())} rows, fewer than the {self.capacity} samples asked for")
        return self

    @property
    def capacity(self) -> int:
        """Samples the store has room for: n, or the budget max_samples."""
        if self.n is not None:
            return int(self.n)
        if self.max_samples is not None:
            return int(self.max_samples)
        return len(self.rows or ())

    has_map: ClassVar[bool] = False

    def layout(self) -> tuple[int, int]:
        """The store's (x, y) sizes: samples along x (room for the capacity), y of size 1."""
        return (self.capacity, 1)

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        return np.arange(self.capacity, dtype=float), np.zeros(1)


def _same_keys(given: dict, coords: list[str], what: str) -> None:
    missing = [c for c in coords if c not in given]
    extra = [k for k in given if k not in coords]
    if missing:
        raise _At(what, f"no value for {', '.join(missing)}")
    if extra:
        raise _At(what, f"{', '.join(extra)} is not in coords")
