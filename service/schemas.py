"""What the routes answer, as pydantic models (the OpenAPI schema and the check that a route
returns what it says). One family per resource, after full-stack-fastapi-template: a study's
registry record (`StudyPublic`), with its phase and scan values when asked for one
(`StudyStatus`), a page of them (`StudyList`); the service's health and the parameter table.

The routes still build plain dicts; these models describe them. Fields a dict does not carry
stay out of the answer (`response_model_exclude_unset`), so the JSON is what it was."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field


class StepProgress(BaseModel):
    """The running step of the continuation phase: one branch, switch or curve, point by point."""

    kind: Literal["branch", "switch", "curve"]
    points: int = Field(description="points the branch or curve has accepted so far")
    max_points: int = Field(description="at most this many (a branch mostly stops earlier, at a bound)")
    parameter: str = Field(description="the continued parameter, as the scan names it")
    value: float = Field(description="the parameter's value at the last point")
    start: float | None = Field(default=None, description="a branch's start value")
    bound: float | None = Field(default=None, description="the bound a branch heads for")


class PhaseProgress(BaseModel):
    """One phase of a study's campaign (docs/campaign.md, "Phases and progress")."""

    name: Literal["integrating", "labelling", "sealing", "continuation"]
    state: Literal["pending", "running", "done"]
    done: int
    total: int = Field(description="continuation: the steps known so far (it grows as branches find bifurcations)")
    unit: Literal["cells", "steps"]
    rate: float | None = Field(default=None, description="units a second over the last minute (measured); "
                               "null before the phase's first unit")
    eta_seconds: float | None = Field(default=None, description="the phase's time left at that rate")
    step: StepProgress | None = Field(default=None, description="continuation: the running step's own progress")


class Progress(BaseModel):
    blocks_done: int
    blocks_total: int
    cells_done: int = Field(description="cells of finished blocks plus those the running blocks report evaluated")
    cells_total: int
    fraction: float
    cells_per_second: float | None = Field(default=None, description="the integration's rate over the last minute")
    eta_seconds: float | None = Field(default=None, description="the running phase's ETA (progress.phase)")
    phase: PhaseProgress | None = Field(default=None, description="the running phase (null: none running)")
    phases: list[PhaseProgress] | None = Field(default=None, description="every phase of the campaign, in order")


class StudyPublic(BaseModel):
    """A study's registry record: state, progress and ETA."""

    id: str
    state: Literal["queued", "running", "done", "failed", "cancelled"]
    priority: int
    created_at: str | None = None
    started_at: str | None = None
    finished_at: str | None = None
    progress: Progress
    error: str | None = None
    cancel_requested: bool | None = False
    owner: str | None = None
    runs: int | None = 0


class KernelsState(BaseModel):
    state: Literal["pending", "compiling", "ready", "failed"]
    step: int
    steps: int
    step_name: str
    elapsed_seconds: float
    typical_first_seconds: float | None = Field(default=None, description="the median of the first compiles "
                                                "measured on this machine (null: none measured yet)")
    typical_measured_on: str | None = Field(default=None, description="the date of the latest of them")
    typical_samples: int = 0
    error: str | None = None


class Stale(BaseModel):
    """A running study whose owner has not renewed its lease in time: the progress shown is
    the last the registry took (the database cannot be written, or the owner stopped)."""

    since: str
    seconds: float
    detail: str


class ScanAxis(BaseModel):
    name: str
    values: list[float]


class StudyStatus(StudyPublic):
    """The record with what the page and `pgt status` show: name, tags, phase (what it does
    or waits for: "queued", "compiling kernels", "starting", "integrating", "labelling",
    "sealing", "continuation", or the final state) and the scan values."""

    name: str | None = None
    tags: list[str] = []
    scan_name: str | None = None
    features: list[str] = Field(default=[], description="the spec's sections with a view of their own: "
                                "orbit_continuation, physical (units), scan2 (a map), samples")
    phase: str | None = None
    kernels: KernelsState | None = None
    scan_values: list[float] | None = None
    scan2_name: str | None = Field(default=None, description="a two-parameter map (spec scan2): its second axis")
    scan2_values: list[float] | None = None
    axes: list[ScanAxis] | None = Field(default=None, description="every scan axis in order (one, or two for a "
                                        "map): its points are addressed by value (and value2), never by index")
    stale: Stale | None = None


class StudyList(BaseModel):
    total: int
    offset: int
    limit: int
    items: list[StudyStatus]


class Health(BaseModel):
    status: Literal["ok"]


class ParameterRow(BaseModel):
    name: str
    kind: str
    default: Any
    unit: str | None = Field(default=None, description="unit: a scale of the dimensionless model (D0, w_n, "
                             "k_sp D0; 1: a pure number) or a physical one (mm, K); none for a choice")
    description: str = Field(default="", description="what the parameter is, one line")
    range: str | None = None


class PhysicalRow(BaseModel):
    name: str
    unit: str
    description: str
    derives: list[str] = Field(default_factory=list, description="the model parameters it sets")


class Parameters(BaseModel):
    parameters: list[ParameterRow]
    physical: list[PhysicalRow] = Field(default_factory=list, description="the fields of a spec's optional "
                                        "`physical:` section, from which parameters are derived and figures and "
                                        "exports get physical units")
