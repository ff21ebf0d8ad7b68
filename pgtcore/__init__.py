"""pgtcore: the multi-state planetary gear train model and its analyses (no I/O)."""

from .evaluate import Evaluation, Integration, Trajectory, check_states, evaluate, initial_states, trajectory
from .geometry import TrainGeometry, train_geometry
from .mesh import MeshTables, geometry_of, mesh_tables
from .motion import Motion
from .params import STIFFNESS_MODELS, ParameterError, Params

__all__ = [
    "Evaluation",
    "Integration",
    "MeshTables",
    "Motion",
    "ParameterError",
    "Params",
    "STIFFNESS_MODELS",
    "TrainGeometry",
    "Trajectory",
    "check_states",
    "evaluate",
    "geometry_of",
    "initial_states",
    "mesh_tables",
    "train_geometry",
    "trajectory",
]
