"""Motion class codes stored per cell, and why a cell is undetermined."""

from __future__ import annotations

from enum import IntEnum

from . import _kernel


class Motion(IntEnum):
    """`period` carries n for PERIODIC and is 0 otherwise. Every class carries evidence:
    PERIODIC a converged, stable orbit (residual, multipliers); CHAOTIC a largest exponent
    lambda T > chaos_tol and 3 standard errors above zero over the stated record;
    QUASIPERIODIC lambda ~ 0 and the Poincare points on closed invariant curves with an
    order-preserving rotation; UNDETERMINED: none of these held (see Reason)."""

    UNDETERMINED = _kernel.M_UNDETERMINED
    PERIODIC = _kernel.M_PERIODIC
    QUASIPERIODIC = _kernel.M_QUASIPERIODIC
    CHAOTIC = _kernel.M_CHAOTIC
    UNBOUNDED = _kernel.M_UNBOUNDED  # |state| exceeded the divergence bound; outputs are NaN


class Reason(IntEnum):
    """Why a cell is UNDETERMINED (NONE for every other class)."""

    NONE = _kernel.R_NONE
    CONTRACTING = _kernel.R_CONTRACTING  # exponent clearly negative, no orbit resolved within the budget
    INCONCLUSIVE = _kernel.R_INCONCLUSIVE  # exponent near zero without an invariant curve
    UNSTABLE_ONLY = _kernel.R_UNSTABLE_ONLY  # shooting found only unstable orbits
    EARLY = _kernel.R_EARLY  # the budget ended before probe_start: a record that early may be a transient
    # still chaotic at the budget while other cells of its parameter value kept escaping from
    # chaos in the last stage: a chaotic transient the budget cannot tell from an attractor
    TRANSIENT = _kernel.R_TRANSIENT
