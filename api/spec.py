"""The study specification: one schema shared by the CLI, the workers and the service.

Structure only: the model's own parameter names and ranges are checked by the worker
(which knows pgtcore) and reported against the same field paths (e.g. `params.zeta_s`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

from .vocabulary import STATE_COORDS

SCAN_ALIASES = {"eps": ("eps1", "eps2"), "F": ("F1", "F2"), "zeta": ("zeta_s", "zeta_r"),
                "D": ("D1", "D2"), "mu": ("mu_s", "mu_r")}
# A spec that does not say how big it may get stays small: ~10 min on 2 cores. The
# overnight studies (Fig. 14: 1.8 M cells) say so with `max_cells`.
DEFAULT_MAX_CELLS = 250_000
# No model input is anywhere near this; beyond it floats overflow in the kernel's tables
# long before they mean anything (per-parameter ranges are pgtcore's, checked by the worker).
MAX_MAGNITUDE = 1e6
MAX_SPEC_BYTES = 1_000_000  # a study file or body; the largest real spec (500 values) is ~10 kB


def _bounded(v: float, what: str = "value") -> float:
    if abs(v) > MAX_MAGNITUDE:
        raise ValueError(f"{what} {v:g} is out of range (|x| <= {MAX_MAGNITUDE:g})")
    return v


class _At(ValueError):
    """Inside a model validator: `field` of the model is wrong, `message` says how. The
    validator turns it into pydantic's error at that field (`field_error`). api imports
    nothing of the project, so this is not pgtcore's FieldError; it never leaves api."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field, self.message = field, message


def _bounded_at(field: str, v: float, what: str) -> float:
    """`_bounded` for a value of `field` (`what` names it within the field)."""
    try:
        return _bounded(v, what)
    except ValueError as err:
        raise _At(field, str(err)) from None


def field_error(title: str, loc: tuple, message: str, value: Any = None) -> ValidationError:
    """A validation error at `loc` inside the model being validated (a model validator's own
    errors are otherwise reported at the model, not at the field they are about)."""
    return ValidationError.from_exception_data(title, [InitErrorDetails(
        type=PydanticCustomError("value_error", "{message}", {"message": message}), loc=loc, input=value)])


class _Strict(BaseModel):
    # strict: no bool for a number, no "4.4" for a float, no 60.0 for a count;
    # allow_inf_nan=False: NaN and Infinity are rejected where they come in, with the field
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class ScanSpec(_Strict):
    """The parameter axis. Values are taken in the order given (the direction matters in
    continuation mode): `start` > `stop` scans downwards."""

    name: str = Field(default="omega", description="the scanned model parameter (a real field of params, see "
                      "`params`), or an alias setting a pair alike: eps (eps1, eps2), F (F1, F2), zeta (zeta_s, "
                      "zeta_r), D (D1, D2), mu (mu_s, mu_r)", examples=["omega", "eps", "F"])
    start: float | None = Field(default=None, description="first value (with stop and num: a linspace)")
    stop: float | None = Field(default=None, description="last value")
    num: int | None = Field(default=None, ge=1, le=1_000_000, description="number of values")
    values: list[float] | None = Field(default=None, description="explicit values, in scan order "
                                       "(instead of start/stop/num)", examples=[[4.4, 4.14]])

    @model_validator(mode="after")
    def _one_form(self) -> "ScanSpec":
        linspace = (self.start, self.stop, self.num)
        if self.values is not None:
            if any(v is not None for v in linspace):
                raise ValueError("give either values or start/stop/num, not both")
            if not self.values:
                raise ValueError("values must not be empty")
            if not all(np.isfinite(self.values)):
                raise ValueError("values must be finite")
            for v in self.values:
                _bounded(v, "scan value")
        elif any(v is None for v in linspace):
            raise ValueError("give start, stop and num (or values)")
        else:
            assert self.start is not None and self.stop is not None  # all given (above)
            if not (np.isfinite(self.start) and np.isfinite(self.stop)):
                raise ValueError("start and stop must be finite")
            _bounded(self.start, "start")
            _bounded(self.stop, "stop")
        return self

    def array(self) -> np.ndarray:
        if self.values is not None:
            return np.asarray(self.values, dtype=float)
        assert self.start is not None and self.stop is not None and self.num is not None  # validated
        return np.linspace(self.start, self.stop, self.num)

    @property
    def targets(self) -> tuple[str, ...]:
        """The Params fields the scan sets (eps sets eps1 and eps2 alike)."""
        return SCAN_ALIASES.get(self.name, (self.name,))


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


def _same_keys(given: dict, coords: list[str], what: str) -> None:
    missing = [c for c in coords if c not in given]
    extra = [k for k in given if k not in coords]
    if missing:
        raise _At(what, f"no value for {', '.join(missing)}")
    if extra:
        raise _At(what, f"{', '.join(extra)} is not in coords")


class IntegrationSpec(_Strict):
    """How each cell is integrated and classified (pgtcore.Integration; docs/model.md).

    `shooting` (default): an adaptive transient of `n_transient` .. `transient_budget`
    periods, periodic orbits solved by Newton (shooting) and confirmed by their Floquet
    multipliers, chaos and quasi-periodicity only with positive evidence over a record of
    `n_record` periods, "undetermined" with its reason otherwise. `fixed`: brute force, a
    transient of exactly `n_transient` periods and one record. `steps_per_period` is a
    minimum: the step never exceeds the fastest natural period / `steps_per_natural_period`.
    """

    method: Literal["shooting", "fixed"] = Field(default="shooting", description="shooting: adaptive transient, Newton on periodic orbits, Floquet verdicts; fixed: brute force")
    n_transient: int = Field(default=32, ge=0, le=1_000_000, description="transient periods before the first check (fixed: all of them)")
    transient_budget: int = Field(default=5000, ge=1, le=1_000_000, description="most periods a cell is integrated: a periodic orbit must capture it by then, and a chaos verdict needs its set to stop escaping (Reason.TRANSIENT otherwise)")
    n_record: int = Field(default=64, ge=2, le=4096, description="recorded periods (Poincare points, rates)")
    steps_per_period: int = Field(default=256, ge=8, le=100_000, description="RK4 steps per forcing period (a minimum)")
    steps_per_natural_period: int = Field(default=32, ge=8, le=4096, description="steps per fastest natural period (bounds the step)")
    early_stop: bool = Field(default=False, description="fixed method: stop a cell's transient once it has converged")
    shoot_tol: float = Field(default=1e-2, gt=0, le=1, description="return distance that starts a Newton solve")
    newton_tol: float = Field(default=1e-10, gt=0, le=1e-4, description="Newton residual accepted for an orbit")
    capture_radius: float = Field(default=0.05, gt=0, le=1, description="relative distance at which a cell is assigned to a known orbit")
    max_period: int = Field(default=32, ge=1, le=2048, description="longest period n searched for")
    chaos_tol: float = Field(default=0.01, ge=0, le=10, description="largest Lyapunov exponent per period (lambda T) above which, beyond 3 standard errors, a response is chaotic")
    probe_start: int = Field(default=256, ge=0, le=1_000_000, description="first period a chaotic or quasi-periodic record is taken at; such a verdict is provisional and stands only once the escapes of its block's cells from chaos have stopped, or at the budget (docs/model.md, transient chaos); escape rates count from here")
    verify_factor: float = Field(default=0.1, gt=0, lt=1, description="a cell's distance to its periodic orbit must fall by this factor before the orbit is its attractor")
    subspace: Literal["constraint", "symmetric"] = Field(
        default="constraint", description="where stability and Lyapunov exponents are judged: constraint, the whole "
        "physical state space; symmetric, only among states with every planet alike (an invariant subspace when the "
        "planets' meshes are in phase and grid.planets is all): what a simulation that never breaks the planets' "
        "symmetry sees. An orbit stable there but not in the whole space is an attractor only of the symmetric model")

    @model_validator(mode="after")
    def _budget(self) -> "IntegrationSpec":
        if self.method == "shooting" and self.transient_budget < self.n_transient:
            raise ValueError("transient_budget must be >= n_transient")
        return self

    def kernel_settings(self) -> dict[str, Any]:
        """The keyword settings of pgtcore.evaluate (same names)."""
        return self.model_dump()


class StorageSpec(_Strict):
    """What is stored and how it is chunked: a block (one task) is one chunk of
    `chunk_scan` x `chunk_x` x `chunk_y` cells."""

    poincare_coords: list[str] = Field(default=["x_s1", "v_s1"], description="state coordinates stored at every Poincare point")
    chunk_scan: int = Field(default=4, ge=1, le=4096, description="scan values per block")
    chunk_x: int = Field(default=16, ge=1, le=4096, description="grid x points per block")
    chunk_y: int = Field(default=16, ge=1, le=4096, description="grid y points per block")

    @field_validator("poincare_coords")
    @classmethod
    def _coord_names(cls, names: list[str]) -> list[str]:
        if not names:
            raise ValueError("at least one coordinate")
        if len(set(names)) != len(names):
            raise ValueError("coordinates must be distinct")
        for name in names:
            if not _is_state_coord(name):
                raise ValueError(f"{name!r} is not a state coordinate like x_s1, v_s1, x_r2, v_r3")
        return names


def _is_state_coord(name: str) -> bool:
    prefix, digits = name[:3], name[3:]
    return prefix in STATE_COORDS and digits.isdigit() and int(digits) >= 1


class StudySpec(_Strict):
    name: str | None = Field(default=None, max_length=200, description="a title for the study list and plots")
    tags: list[str] = Field(default_factory=list, max_length=20, description="free labels to find studies by")
    # scan and grid have no defaults: an empty spec used to be a 1.8 M-cell overnight job
    model: str = Field(default="table1", max_length=64, description="a named model variant (docs/model.md, "
                       "'Model presets'): table1 (the project's reading of the paper), paper-literal-stiffness, "
                       "external-ring-tooth, ring-phase-0, no-temperature, no-friction, rectangular, harmonic, "
                       "harmonic-frictionless-phase-0; `params` override its fields",
                       examples=["table1", "harmonic-frictionless-phase-0"])
    params: dict[str, float | int | str | bool] = Field(
        default_factory=dict, description="model parameters that differ from Table 1 (pgtcore.Params); the "
        "service's OpenAPI schema lists every name with its default and range (GET /parameters)",
        examples=[{"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1}])
    scan: ScanSpec = Field(description="the parameter axis (required)",
                           examples=[{"name": "omega", "values": [4.4, 4.14]}])
    # grid and samples are alternatives (exactly one): a regular grid of two coordinates, or a
    # sampled set in any subspace stored along x (sample index) with y of size 1, so that the
    # blocks, labelling, events and queries treat both alike
    grid: GridSpec | None = Field(default=None, description="the initial values: a grid of two state coordinates "
                                  "(this or samples is required)",
                                  examples=[{"x": {"coord": "x_s", "num": 40}, "y": {"coord": "v_s", "num": 40}}])
    samples: SampleSpec | None = Field(default=None, description="the initial values drawn at random in any state "
                                       "subspace, for basin stability with standard errors (instead of grid)",
                                       examples=[{"sampler": "uniform", "coords": ["x_s", "v_s"],
                                                  "bounds": {"x_s": [-3, 3], "v_s": [-3, 3]},
                                                  "target_error": 0.01, "max_samples": 4096}])
    mode: Literal["grid", "continuation"] = Field(default="grid", description="grid: every cell from its initial "
                                                  "value at every scan value; continuation: each cell follows its "
                                                  "response along the scan (the scan direction matters)")
    integration: IntegrationSpec = Field(default=IntegrationSpec(), description="integration and classification")
    store: StorageSpec = Field(default=StorageSpec(), description="stored coordinates and chunking")
    max_cells: int = Field(default=DEFAULT_MAX_CELLS, ge=1, description="the size this spec may reach "
                           f"(scan values x grid points); default {DEFAULT_MAX_CELLS}, raise it for overnight "
                           "studies (the operator's PGT_MAX_CELLS still applies)")

    @model_validator(mode="wrap")
    @classmethod
    def _initial_values(cls, data: Any, handler: Any) -> "StudySpec":
        # neither grid nor samples: reported at `grid` (the field a spec used to require)
        # together with every other field's error, as a missing required field would be
        missing = isinstance(data, dict) and data.get("grid") is None and data.get("samples") is None
        error = InitErrorDetails(type=PydanticCustomError("missing", "required: give grid (a regular grid of initial "
                                                          "values) or samples (sampled initial values)"),
                                 loc=("grid",), input=data)
        try:
            spec = handler(data)
        except ValidationError as err:
            if not missing:
                raise
            others = [InitErrorDetails(type=PydanticCustomError(e["type"], e["msg"].replace("{", "(").replace("}", ")")),
                                       loc=e["loc"], input=e.get("input")) for e in err.errors()]
            raise ValidationError.from_exception_data(err.title, [*others, error]) from None
        if missing:
            raise ValidationError.from_exception_data(cls.__name__, [error])
        return spec

    @model_validator(mode="after")
    def _size(self) -> "StudySpec":
        if self.grid is not None and self.samples is not None:
            raise field_error("StudySpec", ("samples",), "give either grid or samples, not both")
        if self.samples is not None:
            if self.samples.round_size % min(self.store.chunk_x, self.samples.round_size):
                raise field_error("StudySpec", ("samples", "round_size"), f"{self.samples.round_size} must be a "
                                  f"multiple of store.chunk_x ({self.store.chunk_x}): a round is whole blocks",
                                  self.samples.round_size)
        if self.n_cells > self.max_cells:
            s, x, y = self.shape
            raise ValueError(f"the study has {self.n_cells} cells ({s} scan values x {x} x {y}), more than "
                             f"max_cells = {self.max_cells}; set max_cells: {self.n_cells} in the spec to run it")
        for target in self.scan.targets:
            if target in self.params:
                raise ValueError(f"params.{target} is set by the scan over {self.scan.name}")
        return self

    @property
    def shape(self) -> tuple[int, int, int]:
        if self.samples is not None:  # samples along x (capacity: n or the budget), y of size 1
            return (len(self.scan.array()), self.samples.capacity, 1)
        assert self.grid is not None  # a spec has grid or samples (validated)
        return (len(self.scan.array()), self.grid.x.num, self.grid.y.num)

    @property
    def sampled(self) -> bool:
        return self.samples is not None

    def initial_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """The values of the store's x and y coordinates: the grid's, or sample index and [0]."""
        if self.samples is not None:
            return np.arange(self.samples.capacity, dtype=float), np.zeros(1)
        assert self.grid is not None  # a spec has grid or samples (validated)
        return self.grid.x.array(), self.grid.y.array()

    @property
    def n_cells(self) -> int:
        s, x, y = self.shape
        return s * x * y

    def to_json(self) -> str:
        return self.model_dump_json()


class SpecFileError(ValueError):
    """A study file or text that cannot be read as a spec at all (before validation)."""


def load_spec(source: str | Path | dict[str, Any]) -> StudySpec:
    """A spec from a dict, a JSON/YAML text or a .json/.yaml file.

    Files and texts are limited in size (MAX_SPEC_BYTES) before they are parsed, and YAML
    anchors/aliases are refused: an alias bomb expands exponentially inside the parser."""
    try:
        return _load_spec(source)
    except RecursionError:  # json, PyYAML's composer and pydantic all recurse per level of nesting
        raise SpecFileError(f"the spec is nested deeper than {MAX_SPEC_DEPTH} levels") from None


MAX_SPEC_DEPTH = 64  # far beyond any spec's (its deepest field is 4 levels down)


def _nesting(text: str) -> int:
    """The deepest bracket nesting of a JSON or YAML flow text (strings not excluded: an
    upper bound, checked before any parser recurses)."""
    depth = deepest = 0
    for ch in text:
        if ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth = max(0, depth - 1)
    return deepest


def _depth(value: Any, limit: int) -> int:
    """Nesting of parsed data, up to `limit` + 1 (YAML block style nests by indentation)."""
    stack = [(value, 1)]
    deepest = 0
    while stack:
        v, d = stack.pop()
        deepest = max(deepest, d)
        if deepest > limit:
            break
        if isinstance(v, dict):
            stack.extend((x, d + 1) for x in v.values())
        elif isinstance(v, list):
            stack.extend((x, d + 1) for x in v)
    return deepest


def _load_spec(source: str | Path | dict[str, Any]) -> StudySpec:
    if isinstance(source, dict):
        if _depth(source, MAX_SPEC_DEPTH) > MAX_SPEC_DEPTH:
            raise SpecFileError(f"the spec is nested deeper than {MAX_SPEC_DEPTH} levels")
        return StudySpec.model_validate(source)
    text = str(source)
    path = Path(text)
    if isinstance(source, Path) or ("\n" not in text and len(text) < 4096 and path.suffix in (".yaml", ".yml", ".json")):
        if not path.exists():
            raise SpecFileError(f"{text}: no such file")
        if not path.is_file():
            raise SpecFileError(f"{text}: not a file")
        if path.stat().st_size > MAX_SPEC_BYTES:
            raise SpecFileError(f"{text}: larger than {MAX_SPEC_BYTES} bytes")
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as err:
            raise SpecFileError(f"{path}: cannot be read ({err.__class__.__name__})") from None
    if len(text) > MAX_SPEC_BYTES:
        raise SpecFileError(f"the spec is larger than {MAX_SPEC_BYTES} bytes")
    if _nesting(text) > MAX_SPEC_DEPTH:
        raise SpecFileError(f"the spec is nested deeper than {MAX_SPEC_DEPTH} levels")
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError:
        data = _safe_yaml(text)
    if not isinstance(data, dict):
        raise SpecFileError("a study spec must be a mapping (key: value lines or a JSON object)")
    if _depth(data, MAX_SPEC_DEPTH) > MAX_SPEC_DEPTH:
        raise SpecFileError(f"the spec is nested deeper than {MAX_SPEC_DEPTH} levels")
    return StudySpec.model_validate(data)


def _no_constant(name: str) -> float:
    raise SpecFileError(f"{name} is not a number a study accepts")


def _safe_yaml(text: str) -> Any:
    import yaml

    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None):
                raise SpecFileError("YAML anchors and aliases are not accepted in a study spec")
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise SpecFileError(f"not valid YAML{where}: {problem}") from None
