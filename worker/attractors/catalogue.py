"""What the catalogue stores about an attractor of one scan value."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

NOT_COMPUTED_LABEL = -1  # cell not computed yet
UNBOUNDED_LABEL = -2  # diverged
UNDETERMINED_LABEL = -3  # not an attractor: the cell's motion was not resolved (see its reason)

MOTION_UNDETERMINED, MOTION_PERIODIC, MOTION_QUASIPERIODIC, MOTION_CHAOTIC, MOTION_UNBOUNDED = 0, 1, 2, 3, 4


@dataclass
class Attractor:
    label: int
    motion: int
    period: int
    points: np.ndarray  # (n, C) canonical orbit points (periodic) or the cloud (R, C)
    cells: int = 0
    dsr: float = float("nan")
    branch: int = -1  # follows the response through complete bifurcations (the paper's branches)
    response: int = -1  # one response (same topology) continued along the scan
    state: np.ndarray | None = None  # (4N,) full state on the attractor (a member cell's final state)
    multipliers: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=complex))
    grazing: bool = False
    lyapunov: float = float("nan")

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(self.multipliers).max()) if self.multipliers.size else float("nan")

    @property
    def name(self) -> str:
        if self.motion == MOTION_PERIODIC:
            return f"P{self.period}"
        return {MOTION_QUASIPERIODIC: "QP", MOTION_CHAOTIC: "chaos"}.get(self.motion, "?")
