"""The kernel's array layouts: named indices into the model vector, the integer and float
settings, a cell's results and statistics, the time-dependent coefficients and the step
workspace. Plain ints, so Numba freezes them as constants.

State (4N): [x_s1..x_sN, v_s1..v_sN, x_r1..x_rN, v_r1..v_rN] (pgtcore/vocabulary.py). Meshes
m = 0..N-1 are the sun-planet meshes (coordinate x_s,m), m = N..2N-1 the planet-ring meshes;
a mesh's regime is +1 drive side, 0 separated, -1 back side."""

from __future__ import annotations

from ..vocabulary import Motion, Reason
from .cache import kernel

# model scalar vector
P_N, P_OS, P_OP, P_OC, P_F1, P_F2, P_A1, P_A2, P_D1, P_D2, P_ZS, P_ZR, P_T, P_MUS, P_MUR, P_BOUND = range(16)
N_MODEL = 16

# motion codes and why a cell is undetermined, from the one vocabulary
M_UNDETERMINED, M_PERIODIC, M_QUASIPERIODIC, M_CHAOTIC, M_UNBOUNDED = (
    int(Motion.UNDETERMINED), int(Motion.PERIODIC), int(Motion.QUASIPERIODIC), int(Motion.CHAOTIC),
    int(Motion.UNBOUNDED))
R_NONE, R_CONTRACTING, R_INCONCLUSIVE, R_UNSTABLE_ONLY, R_EARLY, R_TRANSIENT, R_PAST_HORIZON = (
    int(Reason.NONE), int(Reason.CONTRACTING), int(Reason.INCONCLUSIVE), int(Reason.UNSTABLE_ONLY),
    int(Reason.EARLY), int(Reason.TRANSIENT), int(Reason.PAST_HORIZON))

MAX_EVENTS_PER_STEP = 64
MAX_SECTIONS = 32  # Pi_s / Pi_b crossings kept per cell

# integer settings
(I_METHOD, I_N_MIN, I_BUDGET, I_N_RECORD, I_CHECK_EVERY, I_N_MAX, I_NEWTON_ITERS,
 I_PROBE_START, I_PROBE_EVERY, I_LOCATE, I_EARLY_STOP, I_ES_MIN, I_TORUS_LOOK) = range(13)
N_ICFG = 13
METHOD_FIXED, METHOD_SHOOTING = 0, 1
# float settings
F_PERIOD_TOL, F_SHOOT_TOL, F_NEWTON_TOL, F_CAPTURE, F_CHAOS_TOL, F_ES_TOL, F_GRAZE_TOL, F_VERIFY_FACTOR = range(8)
N_FCFG = 8
# per-cell results
(O_PERIOD, O_MOTION, O_LYAP, O_LYAP_ERR, O_RESIDUAL, O_DISTANCE, O_TRANSIENT, O_RECORD, O_REASON,
 O_WORK, O_RHO, O_CAPTURED) = range(12)
N_INFO = 12
# Newton status
S_CONVERGED, S_NOT_CONVERGED, S_DIVERGED = 0, 1, 2

# Statistics of a cell (length n_stats(n)): first the time in each regime, 3 columns per
# mesh (stats[3 m + DRIVE | GAP | BACK]), then, from offset 6N, these entries
DRIVE, GAP, BACK = 0, 1, 2
ST_XS1_MIN, ST_XS1_MAX, ST_PI_S, ST_PI_B, ST_GRAZE, ST_SECTIONS = range(6)


@kernel(inline="always")
def n_stats(n: int) -> int:
    """Length of a cell's statistics vector: regime times (2N meshes x 3), x_s1 min/max,
    Pi_s/Pi_b crossing counts, grazing distance, section entries written."""
    return 6 * n + 6


# Time-dependent coefficients c (7N + 1): block b of N entries starts at b * N
C_KS, C_KR, C_HS, C_HPS, C_H2S, C_HR, C_HPR = range(7)  # stiffness sun/ring, friction factors
C_COS = 7  # c[7N] = cos(w t)


@kernel(inline="always")
def n_coefficients(n: int) -> int:
    return 7 * n + 1


# Step workspace ws (N_WS rows of 4N): RK4 stages, a stage argument, the step's end state,
# the mesh forces (first N entries), the crossing fractions of the 2N meshes, and the two
# right-hand sides of a saltation
W_K1, W_K2, W_K3, W_K4, W_TMP, W_YNEW, W_FS, W_FR, W_CROSS, W_FA, W_FB = range(11)
N_WS = 11
# Coefficient workspace cw (3 rows of 7N + 1): c at the start, middle and end of a substep
CW_START, CW_MID, CW_END = range(3)

# A cell's stage counters between transient periods (cell.py: cell_begin / cell_after), one
# row per cell in flight: integers (periods done, next check, next probe, checks sat on an
# unstable orbit, 1 if an unstable orbit converged, end of a fixed transient) and floats
# (work in period-equivalents, the loose repeat tolerance)
L_K, L_NEXT_CHECK, L_NEXT_PROBE, L_ON_UNSTABLE, L_FOUND_UNSTABLE, L_END = range(6)
N_LANE_INT = 6
L_WORK, L_LOOSE = range(2)
N_LANE_FLOAT = 2
