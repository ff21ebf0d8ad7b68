"""The study specification: one schema shared by the CLI, the workers and the service.

Structure only: the model's own parameter names and ranges are checked by the worker
(which knows pgtcore) and reported against the same field paths (e.g. `params.zeta_s`).
"""

from __future__ import annotations

# one module per section of the spec; every public name (and STATE_COORDS, api.vocabulary's,
# which worker/study/sampling.py reads from here) is re-exported, so `from api.spec import X`
# and `api.spec.X` keep working
from ..vocabulary import STATE_COORDS
from .common import MAX_MAGNITUDE, field_error
from .scan import SCAN_ALIASES, SCAN_POINT, ScanSpec
from .grid import AxisSpec, GridSpec
from .samples import MAX_SAMPLES, MAX_TABLE_ROWS, SAMPLERS, SampleSpec, is_sample_coord
from .integration import IntegrationSpec
from .storage import StorageSpec
from .physical import PhysicalSpec
from .orbit_continuation import BranchStartSpec, CURVE_KINDS, CurveSpec, OrbitContinuationSpec
from .study import DEFAULT_MAX_CELLS, INITIAL_VALUES, StudySpec, has_map, initial_values_kind
from .files import MAX_SPEC_BYTES, MAX_SPEC_DEPTH, SpecFileError, load_spec

__all__ = ["AxisSpec", "BranchStartSpec", "CURVE_KINDS", "CurveSpec", "DEFAULT_MAX_CELLS", "GridSpec",
           "INITIAL_VALUES", "IntegrationSpec", "MAX_MAGNITUDE", "MAX_SAMPLES", "MAX_SPEC_BYTES", "MAX_SPEC_DEPTH",
           "MAX_TABLE_ROWS", "OrbitContinuationSpec", "PhysicalSpec", "SAMPLERS", "SCAN_ALIASES", "SCAN_POINT",
           "STATE_COORDS", "SampleSpec", "ScanSpec", "SpecFileError", "StorageSpec", "StudySpec", "field_error",
           "has_map", "initial_values_kind", "is_sample_coord", "load_spec"]
