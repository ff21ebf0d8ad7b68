"""The study specification: one schema shared by the CLI, the workers and the service.

Structure only: the model's own parameter names and ranges are checked by the worker
(which knows pgtcore) and reported against the same field paths (e.g. `params.zeta_s`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

from .vocabulary import STATE_COORDS

SCAN_ALIASES = {"eps": ("eps1", "eps2"), "F": ("F1", "F2"), "zeta": ("zeta_s", "zeta_r"),
                "D": ("D1", "D2"), "mu": ("mu_s", "mu_r")}
# A spec that does not say how big it may get stays small: ~10 min on 2 cores. The
# overnight studies (Fig. 14: 1.8 M cells) say so with `max_cells`.
DEFAULT_MAX_CELLS = 250_000
SCAN_POINT = "scan_point"  # the store's flattened scan dimension of a two-parameter map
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

    has_map: ClassVar[bool] = True  # its cells form a map over (x, y): basin images

    def layout(self) -> tuple[int, int]:
        """The store's (x, y) sizes: the grid's two axes."""
        return (self.x.num, self.y.num)

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        return self.x.array(), self.y.array()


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
    resolve_budget: int = Field(default=20000, ge=1, le=1_000_000, description="periods a cell still undetermined at transient_budget for a reason other than chaos (contracting, inconclusive, only unstable orbits found) goes on to: a slow approach to a stable orbit that a longer run settles")
    fate_samples: int = Field(default=64, ge=0, le=1_000_000, description="cells per scan value followed on past their predictability horizon on a chaotic set, to measure where its escapes lead (its exit distribution); the other cells past their horizon stop there and get that distribution as their fate (docs/model.md, fates). 0 follows every cell to its escape or the budget")
    subspace: Literal["constraint", "symmetric"] = Field(
        default="constraint", description="where stability and Lyapunov exponents are judged: constraint, the whole "
        "physical state space; symmetric, only among states with every planet alike (an invariant subspace when the "
        "planets' meshes are in phase and grid.planets is all): what a simulation that never breaks the planets' "
        "symmetry sees. An orbit stable there but not in the whole space is an attractor only of the symmetric model")

    kernel: Literal["lockstep", "scalar"] | None = Field(
        default=None, description="lockstep: cells in SIMD lockstep, independent of each other, bit-identical to "
        "scalar without orbit sharing, about 2x faster (the default when unset, unless the workers run with "
        "PGT_KERNEL=scalar); scalar: one cell at a time, the reference, stable orbits of earlier cells offered to "
        "later ones")

    @model_validator(mode="after")
    def _budget(self) -> "IntegrationSpec":
        if self.method == "shooting" and self.transient_budget < self.n_transient:
            raise ValueError("transient_budget must be >= n_transient")
        return self

    def kernel_settings(self) -> dict[str, Any]:
        """The keyword settings of pgtcore.evaluate (same names; an unset kernel is left to
        pgtcore's default)."""
        return self.model_dump(exclude_none=True)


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


class PhysicalSpec(_Strict):
    """The physical quantities the paper leaves unstated, from which dimensionless parameters
    are derived and in which figures, exports and /parameters give physical units
    (worker/study/units.py, docs/model.md "Physical units"). The model is dimensionless in
    t = w_n tau (w_n^2 = k_sp / m_eq) and x = X / D0: D0 and w_n fix every unit. Give D0 and
    either omega_n_hz or mesh_stiffness_N_per_um with equivalent_mass_kg (w_n = sqrt(k/m)).
    Optional, each deriving model parameters (which `params` and the scan must then leave
    alone): input_speed_rpm (the sun's speed, ring fixed) -> omega; load_N (mean mesh force
    per planet) or input_torque_Nm (on the sun) -> F1 = F2 = load / (k_sp D0); backlash_um
    (half backlash) -> D1 = D2 = backlash / D0."""

    D0_um: float = Field(gt=0, le=1e4, description="displacement scale D0 in micrometres (x = X / D0)")
    omega_n_hz: float | None = Field(default=None, gt=0, le=1e7, description="natural frequency f_n = w_n / 2 pi "
                                     "in Hz (or mesh_stiffness_N_per_um with equivalent_mass_kg)")
    mesh_stiffness_N_per_um: float | None = Field(default=None, gt=0, le=1e6, description="mean sun-planet mesh "
                                                  "stiffness k_sp in N/um")
    equivalent_mass_kg: float | None = Field(default=None, gt=0, le=1e6, description="equivalent mass m_eq in kg "
                                             "(the paper's Sect. 2.4)")
    input_speed_rpm: float | None = Field(default=None, gt=0, le=1e6, description="sun speed in rpm, ring fixed: "
                                          "derives omega = 2 pi f_mesh / w_n")
    load_N: float | None = Field(default=None, gt=0, le=1e9, description="mean mesh force per planet in N: "
                                 "derives F1 = F2 = load / (k_sp D0)")
    input_torque_Nm: float | None = Field(default=None, gt=0, le=1e9, description="torque on the sun in N m: the "
                                          "load is torque / (sun base radius x planets)")
    backlash_um: float | None = Field(default=None, ge=0, le=1e4, description="half backlash in micrometres: "
                                      "derives D1 = D2 = backlash / D0")

    @model_validator(mode="after")
    def _one_time_scale(self) -> "PhysicalSpec":
        pair = (self.mesh_stiffness_N_per_um, self.equivalent_mass_kg)
        if self.omega_n_hz is None and None in pair:
            raise field_error("PhysicalSpec", ("omega_n_hz",), "give omega_n_hz, or mesh_stiffness_N_per_um and "
                              "equivalent_mass_kg (w_n = sqrt(k / m))")
        if self.omega_n_hz is not None and None not in pair:
            raise field_error("PhysicalSpec", ("omega_n_hz",), "give omega_n_hz or the stiffness and the mass, not "
                              "both (they fix w_n twice)", self.omega_n_hz)
        if self.load_N is not None and self.input_torque_Nm is not None:
            raise field_error("PhysicalSpec", ("load_N",), "give load_N or input_torque_Nm, not both", self.load_N)
        if (self.load_N is not None or self.input_torque_Nm is not None) and self.mesh_stiffness_N_per_um is None:
            raise field_error("PhysicalSpec", ("mesh_stiffness_N_per_um",), "a load in N needs the mesh stiffness "
                              "(F = load / (k_sp D0))")
        return self

    @property
    def omega_n(self) -> float:
        """w_n in rad/s."""
        if self.omega_n_hz is not None:
            return 2 * np.pi * self.omega_n_hz
        assert self.mesh_stiffness_N_per_um is not None and self.equivalent_mass_kg is not None  # validated
        return float(np.sqrt(self.mesh_stiffness_N_per_um * 1e6 / self.equivalent_mass_kg))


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


def _bounded_or_field(title: str, name: str, value: float) -> None:
    if not np.isfinite(value) or abs(value) > MAX_MAGNITUDE:
        raise field_error(title, (name,), f"{value!r} is not a finite number with |x| <= {MAX_MAGNITUDE:g}", value)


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
    scan2: ScanSpec | None = Field(default=None, description="a second parameter axis: a two-parameter map "
                                   "(every value of scan at every value of scan2; each slice of fixed scan2 is "
                                   "labelled and linked along scan as a one-axis study). Grid mode with a grid "
                                   "of initial values only", examples=[{"name": "eps", "start": 0.01, "stop": 0.2,
                                                                        "num": 40}])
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
    physical: PhysicalSpec | None = Field(default=None, description="optional physical scales (D0, w_n, speed, "
                                          "load, backlash): derived parameters and physical units in figures and "
                                          "exports", examples=[{"D0_um": 10, "omega_n_hz": 2000,
                                                                "input_speed_rpm": 3000}])
    mode: Literal["grid", "continuation"] = Field(default="grid", description="grid: every cell from its initial "
                                                  "value at every scan value; continuation: each cell follows its "
                                                  "response along the scan (the scan direction matters)")
    integration: IntegrationSpec = Field(default=IntegrationSpec(), description="integration and classification")
    orbit_continuation: OrbitContinuationSpec | None = Field(
        default=None, description="after the grid: continue periodic orbits in the scan parameter over the scan's "
        "range, stable and unstable, with located bifurcations and two-parameter curves (not mode: continuation, "
        "which seeds each scan value from the previous one)",
        examples=[{"starts": [{"at": 0.02, "period": 1}], "curves": [{"kind": "fold", "second": "F", "start": 0.1,
                                                                        "stop": 0.3}]}])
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
        if self.scan2 is not None:
            self._second_axis(self.scan2)
        if self.n_cells > self.max_cells:
            s, x, y = self.shape
            values = f"{s} scan values" if self.scan2 is None else f"{len(self.scan.array())} x " \
                f"{len(self.scan2.array())} scan values"
            raise ValueError(f"the study has {self.n_cells} cells ({values} x {x} x {y}), more than "
                             f"max_cells = {self.max_cells}; set max_cells: {self.n_cells} in the spec to run it")
        for target in self.scan.targets:
            if target in self.params:
                raise ValueError(f"params.{target} is set by the scan over {self.scan.name}")
        oc = self.orbit_continuation
        if oc is not None:
            scan = self.scan.array()
            for i, start in enumerate(oc.starts):
                if not scan.min() <= start.at <= scan.max():
                    raise field_error("StudySpec", ("orbit_continuation", "starts", i, "at"), f"{start.at:g} is "
                                      f"outside the scan's range [{scan.min():g}, {scan.max():g}]", start.at)
            for i, curve in enumerate(oc.curves):
                if SCAN_ALIASES.get(curve.second, (curve.second,)) == self.scan.targets or curve.second == self.scan.name:
                    raise field_error("StudySpec", ("orbit_continuation", "curves", i, "second"),
                                      f"must differ from the scan parameter {self.scan.name}", curve.second)
        return self

    def _second_axis(self, scan2: ScanSpec) -> None:
        """A second scan axis: another parameter than the first (eps and eps1 overlap), no
        parameter that params also sets, and a study kind whose slices are independent."""
        overlap = set(scan2.targets) & set(self.scan.targets)
        if overlap or scan2.name == self.scan.name:
            raise field_error("StudySpec", ("scan2", "name"), f"{scan2.name} must differ from the first scan "
                              f"parameter {self.scan.name} (both set {', '.join(sorted(overlap or {scan2.name}))})",
                              scan2.name)
        for target in scan2.targets:
            if target in self.params:
                raise field_error("StudySpec", ("params", target), f"params.{target} is set by the scan over "
                                  f"{scan2.name} (scan2)", self.params[target])
        if self.samples is not None:
            raise field_error("StudySpec", ("scan2",), "a two-parameter map takes a grid of initial values, not "
                              "samples (one basin-stability campaign per parameter point is not built)", None)
        if self.mode == "continuation":
            raise field_error("StudySpec", ("mode",), "a two-parameter map is computed in grid mode (continuation "
                              "along a flattened scan would seed one slice from another)", self.mode)

    @property
    def scan_axes(self) -> tuple[ScanSpec, ...]:
        """The scan axes: (scan,) or, for a two-parameter map, (scan, scan2)."""
        return (self.scan,) if self.scan2 is None else (self.scan, self.scan2)

    def scan_points(self) -> tuple[np.ndarray, ...]:
        """The values of every scan axis at every point of the store's (flattened) scan
        dimension, in store order: scan2-major, so that point k is (scan[k % n], scan2[k // n])
        and each slice of fixed scan2 is one contiguous run of the first scan."""
        first = self.scan.array()
        if self.scan2 is None:
            return (first,)
        second = self.scan2.array()
        return (np.tile(first, len(second)), np.repeat(second, len(first)))

    def scan_targets(self) -> tuple[str, ...]:
        """Every Params field a scan axis sets."""
        return tuple(t for axis in self.scan_axes for t in axis.targets)

    @property
    def initial_values(self) -> "GridSpec | SampleSpec":
        """The one initial-values field the spec sets (validated: exactly one)."""
        values = getattr(self, initial_values_kind(self))
        assert values is not None
        return values

    @property
    def shape(self) -> tuple[int, int, int]:
        """The store's (scan, x, y) sizes; a two-parameter map's scan is both axes flattened."""
        n = len(self.scan.array()) * (1 if self.scan2 is None else len(self.scan2.array()))
        return (n, *self.initial_values.layout())

    def initial_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """The values of the store's x and y coordinates."""
        return self.initial_values.axes()

    def dimension_names(self) -> dict[str, str]:
        """What the store's axes (scan, x, y) are called in the data: the scanned parameter,
        the grid's state coordinates of planet 1 (a sampled study: `sample` and `y`)."""
        if self.samples is not None:
            return {"scan": self.scan.name, "x": "sample", "y": "y"}
        assert self.grid is not None  # a spec has grid or samples (validated)
        # a two-parameter map: the flattened scan dimension is `scan_point`, with the two
        # parameters as its coordinates (the view unstacks it: api.views.named)
        scan = self.scan.name if self.scan2 is None else SCAN_POINT
        return {"scan": scan, "x": self.grid.x.coord + "1", "y": self.grid.y.coord + "1"}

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


# the spec fields that define a study's initial values, one kind each (worker/study/initial_values.py
# holds the strategy of each kind)
INITIAL_VALUES: dict[str, type[GridSpec] | type[SampleSpec]] = {"grid": GridSpec, "samples": SampleSpec}


def initial_values_kind(spec: StudySpec | dict) -> str:
    """The initial-values field a (validated) spec or spec dict sets."""
    given = spec.get if isinstance(spec, dict) else lambda kind: getattr(spec, kind)
    return next(kind for kind in INITIAL_VALUES if given(kind) is not None)


def has_map(spec: StudySpec | dict) -> bool:
    """Whether the study's cells form a map over (x, y) (basin images), e.g. a grid; not samples."""
    if isinstance(spec, StudySpec):
        return spec.initial_values.has_map
    return INITIAL_VALUES[initial_values_kind(spec)].has_map
