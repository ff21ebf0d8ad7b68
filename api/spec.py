"""The study specification: one schema shared by the CLI, the workers and the service.

Structure only: the model's own parameter names and ranges are checked by the worker
(which knows pgtcore) and reported against the same field paths (e.g. `params.zeta_s`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

STATE_COORDS = ("x_s", "v_s", "x_r", "v_r")
SCAN_ALIASES = {"eps": ("eps1", "eps2"), "F": ("F1", "F2"), "zeta": ("zeta_s", "zeta_r"),
                "D": ("D1", "D2"), "mu": ("mu_s", "mu_r")}
DEFAULT_MAX_CELLS = 20_000_000
# No model input is anywhere near this; beyond it floats overflow in the kernel's tables
# long before they mean anything (per-parameter ranges are pgtcore's, checked by the worker).
MAX_MAGNITUDE = 1e6
MAX_SPEC_BYTES = 1_000_000  # a study file or body; the largest real spec (500 values) is ~10 kB


def _bounded(v: float, what: str = "value") -> float:
    if abs(v) > MAX_MAGNITUDE:
        raise ValueError(f"{what} {v:g} is out of range (|x| <= {MAX_MAGNITUDE:g})")
    return v


class _Strict(BaseModel):
    # strict: no bool for a number, no "4.4" for a float, no 60.0 for a count;
    # allow_inf_nan=False: NaN and Infinity are rejected where they come in, with the field
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class ScanSpec(_Strict):
    """The parameter axis. Values are taken in the order given (the direction matters in
    continuation mode): `start` > `stop` scans downwards."""

    name: str = "omega"
    start: float | None = None
    stop: float | None = None
    num: int | None = Field(default=None, ge=1, le=1_000_000)
    values: list[float] | None = None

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
        elif not (np.isfinite(self.start) and np.isfinite(self.stop)):
            raise ValueError("start and stop must be finite")
        else:
            _bounded(self.start, "start")
            _bounded(self.stop, "stop")
        return self

    def array(self) -> np.ndarray:
        if self.values is not None:
            return np.asarray(self.values, dtype=float)
        return np.linspace(self.start, self.stop, self.num)

    @property
    def targets(self) -> tuple[str, ...]:
        """The Params fields the scan sets (eps sets eps1 and eps2 alike)."""
        return SCAN_ALIASES.get(self.name, (self.name,))


class AxisSpec(_Strict):
    coord: Literal["x_s", "v_s", "x_r", "v_r"]
    start: float = -3.0
    stop: float = 3.0
    num: int = Field(default=60, ge=1, le=100_000)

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

    x: AxisSpec = AxisSpec(coord="x_s")
    y: AxisSpec = AxisSpec(coord="v_s")
    planets: Literal["all", "first"] = "all"
    fixed: dict[str, float] = Field(default_factory=lambda: {"x_r": 0.0, "v_r": 0.0})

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


class IntegrationSpec(_Strict):
    """How each cell is integrated and classified (pgtcore.Integration; docs/model.md).

    `shooting` (default): an adaptive transient of `n_transient` .. `transient_budget`
    periods, periodic orbits solved by Newton (shooting) and confirmed by their Floquet
    multipliers, chaos and quasi-periodicity only with positive evidence over a record of
    `n_record` periods, "undetermined" with its reason otherwise. `fixed`: brute force, a
    transient of exactly `n_transient` periods and one record. `steps_per_period` is a
    minimum: the step never exceeds the fastest natural period / `steps_per_natural_period`.
    """

    method: Literal["shooting", "fixed"] = "shooting"
    n_transient: int = Field(default=32, ge=0, le=1_000_000)
    transient_budget: int = Field(default=3000, ge=1, le=1_000_000)
    n_record: int = Field(default=64, ge=2, le=4096)
    steps_per_period: int = Field(default=256, ge=8, le=100_000)
    steps_per_natural_period: int = Field(default=32, ge=8, le=4096)
    early_stop: bool = False
    shoot_tol: float = Field(default=1e-2, gt=0, le=1)
    newton_tol: float = Field(default=1e-10, gt=0, le=1e-4)
    capture_radius: float = Field(default=0.05, gt=0, le=1)
    max_period: int = Field(default=32, ge=1, le=2048)
    chaos_tol: float = Field(default=0.01, ge=0, le=10)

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

    poincare_coords: list[str] = ["x_s1", "v_s1"]
    chunk_scan: int = Field(default=4, ge=1, le=4096)
    chunk_x: int = Field(default=16, ge=1, le=4096)
    chunk_y: int = Field(default=16, ge=1, le=4096)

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
    params: dict[str, float | int | str | bool] = Field(default_factory=dict)
    scan: ScanSpec = ScanSpec(start=5.0, stop=0.01, num=500)
    grid: GridSpec = GridSpec()
    mode: Literal["grid", "continuation"] = "grid"
    integration: IntegrationSpec = IntegrationSpec()
    store: StorageSpec = StorageSpec()
    max_cells: int = Field(default=DEFAULT_MAX_CELLS, ge=1)

    @model_validator(mode="after")
    def _size(self) -> "StudySpec":
        if self.n_cells > self.max_cells:
            raise ValueError(f"the study has {self.n_cells} cells, more than max_cells = {self.max_cells}")
        for target in self.scan.targets:
            if target in self.params:
                raise ValueError(f"params.{target} is set by the scan over {self.scan.name}")
        return self

    @property
    def shape(self) -> tuple[int, int, int]:
        return (len(self.scan.array()), self.grid.x.num, self.grid.y.num)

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
    if isinstance(source, dict):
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
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError:
        data = _safe_yaml(text)
    if not isinstance(data, dict):
        raise SpecFileError("a study spec must be a mapping (key: value lines or a JSON object)")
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
