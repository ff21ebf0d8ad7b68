"""Motion class codes stored per cell."""

from __future__ import annotations

from enum import IntEnum

from . import _kernel


class Motion(IntEnum):
    """`period` carries n for PERIODIC and is 0 otherwise."""

    UNDETERMINED = _kernel.M_UNDETERMINED
    PERIODIC = _kernel.M_PERIODIC
    QUASIPERIODIC = _kernel.M_QUASIPERIODIC  # not periodic up to max_period, lambda T <= chaos_tol
    CHAOTIC = _kernel.M_CHAOTIC  # largest Lyapunov exponent * T > chaos_tol
    UNBOUNDED = _kernel.M_UNBOUNDED  # |state| exceeded the divergence bound; outputs are NaN
