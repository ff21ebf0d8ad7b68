"""A validated study: the spec resolved against pgtcore (parameters per scan value, initial
states per tile) and its block layout."""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from functools import cached_property

import numpy as np

import pgtcore
from api.spec import StudySpec, load_spec

STATE_INDEX = {"x_s": 0, "v_s": 1, "x_r": 2, "v_r": 3}  # block of N in the 4N state


class SpecError(ValueError):
    """A study spec that is structurally valid but wrong for the model; `field` is its path."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


@dataclass(frozen=True)
class Study:
    spec: StudySpec

    @classmethod
    def from_spec(cls, spec: StudySpec | str | dict) -> "Study":
        spec = spec if isinstance(spec, StudySpec) else load_spec(spec)
        study = cls(spec)
        study.validate()
        return study

    # -- parameters ---------------------------------------------------------------------
    @cached_property
    def base(self) -> pgtcore.Params:
        names = {f.name for f in dataclasses.fields(pgtcore.Params)}
        for key in self.spec.params:
            if key not in names:
                raise SpecError(f"params.{key}", "not a model parameter")
        try:
            return pgtcore.Params(**self.spec.params)
        except pgtcore.ParameterError as err:
            raise SpecError(f"params.{err.field}", str(err).split(": ", 1)[1]) from None
        except TypeError as err:
            raise SpecError("params", str(err)) from None

    @cached_property
    def scan_values(self) -> np.ndarray:
        return self.spec.scan.array()

    def params_at(self, k: int) -> pgtcore.Params:
        value = float(self.scan_values[k])
        return self.base.replace(**{t: value for t in self.spec.scan.targets})

    def validate(self) -> None:
        names = {f.name for f in dataclasses.fields(pgtcore.Params)}
        for target in self.spec.scan.targets:
            if target not in names or target in ("n_planets", "stiffness", "temperature_effect"):
                raise SpecError("scan.name", f"{self.spec.scan.name!r} is not a scalar model parameter")
        base = self.base
        # Every scalar constraint of Params is an interval: the smallest and the largest
        # scan value decide for all of them (a million-value scan validates in microseconds).
        for k in {int(np.argmin(self.scan_values)), int(np.argmax(self.scan_values))}:
            try:
                self.params_at(k)
            except pgtcore.ParameterError as err:
                raise SpecError(f"scan.values[{k}]", str(err)) from None
        for name in self.spec.store.poincare_coords:
            if int(name[3:]) > base.n_planets:
                raise SpecError("store.poincare_coords", f"{name}: there are {base.n_planets} planets")
        integ = self.spec.integration
        if integ.n_record < 2:
            raise SpecError("integration.n_record", "must be >= 2")

    # -- layout ---------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int, int]:
        return self.spec.shape

    @property
    def chunks(self) -> tuple[int, int, int]:
        s = self.spec.store
        shape = self.shape
        return (min(s.chunk_scan, shape[0]), min(s.chunk_x, shape[1]), min(s.chunk_y, shape[2]))

    @property
    def block_grid(self) -> tuple[int, int, int]:
        return tuple(-(-n // c) for n, c in zip(self.shape, self.chunks))  # type: ignore[return-value]

    def blocks(self) -> list[tuple[int, int, int]]:
        return list(itertools.product(*(range(n) for n in self.block_grid)))

    def block_slices(self, block: tuple[int, int, int]) -> tuple[slice, slice, slice]:
        return tuple(slice(b * c, min((b + 1) * c, n)) for b, c, n in zip(block, self.chunks, self.shape))  # type: ignore[return-value]

    def poincare_index(self) -> list[int]:
        n = self.base.n_planets
        return [STATE_INDEX[name[:3]] * n + int(name[3:]) - 1 for name in self.spec.store.poincare_coords]

    # -- initial states ---------------------------------------------------------------------
    def initial_states(self, xs: slice, ys: slice) -> np.ndarray:
        """States (len(xs) * len(ys), 4N) of a tile, x-major.

        'all': every planet takes the grid and fixed values. 'first': planet 1 takes the grid
        values, the others the fixed ones, and the kinematic constraint x_s1 + x_r1 = x_sj + x_rj
        (same for velocities) is met by planet 1's partner coordinate (a physical rotation of
        planet 1), or by the other planets' ring coordinate when both are on the grid."""
        g = self.spec.grid
        xv, yv = np.meshgrid(g.x.array()[xs], g.y.array()[ys], indexing="ij")
        on_grid = {g.x.coord: xv.ravel(), g.y.coord: yv.ravel()}
        cells = xv.size
        n = self.base.n_planets
        y = np.empty((cells, 4 * n))

        def put(coord: str, first: np.ndarray | float, others: np.ndarray | float) -> None:
            i = STATE_INDEX[coord] * n
            y[:, i] = first
            y[:, i + 1 : i + n] = np.broadcast_to(np.asarray(others, dtype=float).reshape(-1, 1) if np.ndim(others) else others, (cells, n - 1))

        for sun, ring in (("x_s", "x_r"), ("v_s", "v_r")):
            fs, fr = g.values_of(sun), g.values_of(ring)
            a, b = on_grid.get(sun), on_grid.get(ring)
            if g.planets == "all":
                put(sun, a if a is not None else fs, a if a is not None else fs)
                put(ring, b if b is not None else fr, b if b is not None else fr)
            elif a is None and b is None:
                put(sun, fs, fs)
                put(ring, fr, fr)
            elif b is None:
                put(sun, a, fs)
                put(ring, fs + fr - a, fr)
            elif a is None:
                put(ring, b, fr)
                put(sun, fs + fr - b, fs)
            else:
                put(sun, a, fs)
                put(ring, b, a + b - fs)
        return y
