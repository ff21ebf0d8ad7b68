"""The study spec itself (`StudySpec`): its sections, their consistency with each other, the
store's shape, and which initial values a spec sets."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

from .common import _Strict, field_error
from .grid import GridSpec
from .integration import IntegrationSpec
from .orbit_continuation import OrbitContinuationSpec
from .physical import PhysicalSpec
from .samples import SampleSpec
from .scan import SCAN_ALIASES, SCAN_POINT, ScanSpec
from .storage import StorageSpec

# A spec that does not say how big it may get stays small: ~10 min on 2 cores. The
# overnight studies (Fig. 14: 1.8 M cells) say so with `max_cells`.
DEFAULT_MAX_CELLS = 250_000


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
