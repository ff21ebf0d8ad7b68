"""pgtcore: the multi-state planetary gear train model and its analyses (no I/O)."""

from .evaluate import MAX_SECTIONS, Evaluation, KnownOrbits, evaluate, settle_batch
from .integration import Integration, Prepared, effective_steps_per_period, fastest_natural_frequency, prepare
from .series import Trajectory, dense_series, stroboscopic, trajectory
from .states import check_states, constraint_basis, initial_states, state_basis, symmetric_basis
from .errors import FieldError
from .geometry import TrainGeometry, train_geometry
from .mesh import MeshTables, geometry_of, mesh_tables, reference_load_effect, stiffness_summary
from .orbits import Orbit, monodromy, period_map, shoot
from .params import RING_MESH_STIFFNESS, RING_TOOTH_MODELS, STIFFNESS_MODELS, ParameterError, Params
from .presets import DEFAULT_PRESET, PRESETS, Preset, preset_fields
from .survival import EscapeRate, chaotic_sets, escape_rate, escapes_stopped, horizon_periods, survival_curve
from .vocabulary import (LABEL_NAMES, MOTION_NAMES, NOT_COMPUTED_LABEL, STATE_COORDS, STATE_INDEX, TRANSIENT_LABEL,
                         UNBOUNDED_LABEL, UNDETERMINED_LABEL, Fate, Motion, Reason, attractor_name, constraint_violation, state_index,
                         state_names)

__all__ = [
    "LABEL_NAMES",
    "MOTION_NAMES",
    "NOT_COMPUTED_LABEL",
    "STATE_COORDS",
    "STATE_INDEX",
    "TRANSIENT_LABEL",
    "UNBOUNDED_LABEL",
    "UNDETERMINED_LABEL",
    "attractor_name",
    "constraint_violation",
    "state_index",
    "state_names",
    "DEFAULT_PRESET",
    "MAX_SECTIONS",
    "PRESETS",
    "Prepared",
    "Preset",
    "EscapeRate",
    "Evaluation",
    "FieldError",
    "Integration",
    "KnownOrbits",
    "MeshTables",
    "Fate",
    "Motion",
    "Orbit",
    "Reason",
    "ParameterError",
    "Params",
    "RING_MESH_STIFFNESS",
    "RING_TOOTH_MODELS",
    "STIFFNESS_MODELS",
    "TrainGeometry",
    "Trajectory",
    "check_states",
    "constraint_basis",
    "dense_series",
    "effective_steps_per_period",
    "fastest_natural_frequency",
    "chaotic_sets",
    "escape_rate",
    "horizon_periods",
    "escapes_stopped",
    "evaluate",
    "geometry_of",
    "initial_states",
    "mesh_tables",
    "monodromy",
    "reference_load_effect",
    "period_map",
    "prepare",
    "preset_fields",
    "settle_batch",
    "shoot",
    "state_basis",
    "stiffness_summary",
    "stroboscopic",
    "survival_curve",
    "symmetric_basis",
    "train_geometry",
    "trajectory",
]
