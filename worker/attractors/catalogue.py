"""What the catalogue stores about an attractor of one scan value; the reserved labels come
from the one vocabulary (pgtcore/vocabulary.py) and are re-exported here for the labelling."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pgtcore.vocabulary import (LABEL_NAMES, MOTION_NAMES, NOT_COMPUTED_LABEL, TRANSIENT_LABEL,
                                UNBOUNDED_LABEL, UNDETERMINED_LABEL, Motion, attractor_name)

# the service imports only api and worker: it takes the vocabulary from here
__all__ = ["LABEL_NAMES", "MOTION_NAMES", "NOT_COMPUTED_LABEL", "TRANSIENT_LABEL", "UNBOUNDED_LABEL",
           "UNDETERMINED_LABEL", "Attractor", "Motion", "attractor_name"]


@dataclass
class Attractor:
    """One attractor of one scan value, as the labelling finds it (points, cells, multipliers)
    or as a reader of a finished store sees it (`fraction`, the mean `dir`/`bdir` of its cells
    and the stored `radius`; paper/evidence.py)."""

    label: int
    motion: int  # a pgtcore.Motion code
    period: int
    points: np.ndarray = field(default_factory=lambda: np.empty((0, 0)), repr=False)  # (n, C) canonical orbit points (periodic) or the cloud (R, C)
    cells: int = 0
    dsr: float = float("nan")
    branch: int = -1  # follows the response through complete bifurcations (the paper's branches)
    response: int = -1  # one response (same topology) continued along the scan
    state: np.ndarray | None = field(default=None, repr=False)  # (4N,) full state on the attractor (a member cell's final state)
    multipliers: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=complex))
    grazing: bool = False
    lyapunov: float = float("nan")
    fraction: float = float("nan")  # share of the scan value's initial values (a finished store's catalogue)
    dir: float = float("nan")
    bdir: float = float("nan")
    radius: float = float("nan")  # the stored spectral radius, where the multipliers are not at hand

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(self.multipliers).max()) if self.multipliers.size else self.radius

    @property
    def name(self) -> str:
        return attractor_name(self.motion, self.period)
