"""The words every layer uses for a cell: its motion class, why it is undetermined, the
reserved attractor labels, their display names, and the layout of the 4N state with its
kinematic constraint. Defined once here (numpy only, nothing of the project) and imported
everywhere; the Numba kernel (`_kernel/layout.py`) keeps plain int constants derived from these, and
`api/` (which imports nothing of the project) keeps copies that a test holds equal
(tests/physics/test_vocabulary.py): the store writes the code tables into its attrs
(`motion_codes`, `reason_codes`) and `api.views` reads them from there.

Stored names are the members' lower-case names (`quasiperiodic`, `chaotic`, ...): the
stores written so far carry them, so they do not change. Display names (`MOTION_NAMES`,
`LABEL_NAMES`) are for people; `attractor_name` is the one short name of an attractor
(P3, quasi-periodic, chaotic) used by the catalogue, the page, the figures and the paper.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Motion(IntEnum):
    """`period` carries n for PERIODIC and is 0 otherwise. Every class carries evidence:
    PERIODIC a converged, stable orbit (residual, multipliers); CHAOTIC a largest exponent
    lambda T > chaos_tol and 3 standard errors above zero over the stated record;
    QUASIPERIODIC lambda ~ 0 and the Poincare points on closed invariant curves with an
    order-preserving rotation; UNDETERMINED: none of these held (see Reason)."""

    UNDETERMINED = 0
    PERIODIC = 1
    QUASIPERIODIC = 2
    CHAOTIC = 3
    UNBOUNDED = 4  # |state| exceeded the divergence bound; outputs are NaN


class Reason(IntEnum):
    """Why a cell is UNDETERMINED (NONE for every other class)."""

    NONE = 0
    CONTRACTING = 1  # exponent clearly negative, no orbit resolved within the budget
    INCONCLUSIVE = 2  # exponent near zero without an invariant curve
    UNSTABLE_ONLY = 3  # shooting found only unstable orbits
    # 4 was NO_REPEAT, removed unused; not reused, so that a code keeps one meaning in every store
    EARLY = 5  # the budget ended before probe_start: a record that early may be a transient
    # still chaotic at the budget while other cells of its parameter value kept escaping from
    # chaos in the last stage: a chaotic transient the budget cannot tell from an attractor
    TRANSIENT = 6
    # chaotic past its predictability horizon (ln(1/eps_machine) / lambda periods on the chaotic
    # set): its fate at double precision is a sample, so it is not followed; its asymptotic fate
    # is the exit distribution of its chaotic set, measured on the cells followed to escape
    PAST_HORIZON = 7


class Fate(IntEnum):
    """How a cell's asymptotic fate is known. PREDICTABLE: the cell settled (or stood) before
    its predictability horizon, or never wandered on a chaotic set: its own label is exact.
    FOLLOWED: past its horizon on a chaotic set and followed on as one of the set's samples:
    where it went is one draw of the set's exit distribution. STOPPED: past its horizon and
    not followed: its fate is the set's exit distribution."""

    PREDICTABLE = 0
    FOLLOWED = 1
    STOPPED = 2


MOTION_NAMES = {Motion.UNDETERMINED: "undetermined", Motion.PERIODIC: "periodic",
                Motion.QUASIPERIODIC: "quasi-periodic", Motion.CHAOTIC: "chaotic", Motion.UNBOUNDED: "unbounded"}
REASON_NAMES = {r: r.name.lower().replace("_", " ") for r in Reason}

# Attractor labels at or above 0 number a scan value's attractors; the negative ones are reserved.
NOT_COMPUTED_LABEL = -1  # cell not computed yet
UNBOUNDED_LABEL = -2  # diverged
UNDETERMINED_LABEL = -3  # not an attractor: the cell's motion was not resolved (see its reason)
# past its predictability horizon on a transient chaotic set: no individual fate, the set's
# exit distribution instead (the store's fate_exit_* tables)
TRANSIENT_LABEL = -4
LABEL_NAMES = {NOT_COMPUTED_LABEL: "not computed", UNBOUNDED_LABEL: "unbounded", UNDETERMINED_LABEL: "undetermined",
               TRANSIENT_LABEL: "chaotic transient"}
RESERVED_OFFSET = -TRANSIENT_LABEL  # label + RESERVED_OFFSET >= 0 for every label, reserved ones first
# in figures and on the page an undetermined cell is said to be what it is for a reader of a basin map
LABEL_DISPLAY = {**LABEL_NAMES, UNDETERMINED_LABEL: "not converged (undetermined)",
                 TRANSIENT_LABEL: "transient chaotic set (fate: its exit distribution)"}


def stored_codes(codes: type[IntEnum]) -> dict[str, str]:
    """A code table as the store writes it into its attrs: {"0": "undetermined", ...}."""
    return {str(int(c)): c.name.lower() for c in codes}


def attractor_name(motion: int, period: int) -> str:
    """The short name of an attractor: P<n> for a periodic orbit, else its motion's display name."""
    if motion == Motion.PERIODIC:
        return f"P{period}"
    return MOTION_NAMES.get(motion, "?")  # type: ignore[call-overload]


# -- the state ---------------------------------------------------------------------------------
# 4N values [x_s1..x_sN, v_s1..v_sN, x_r1..x_rN, v_r1..v_rN]: sun-mesh deflections, their
# velocities, ring-mesh deflections, their velocities, N planets each.
STATE_COORDS = ("x_s", "v_s", "x_r", "v_r")
STATE_INDEX = {c: k for k, c in enumerate(STATE_COORDS)}  # block of N in the 4N state


def state_names(n_planets: int) -> list[str]:
    """The 4N coordinate names in the order of the state vector (x_s1, .., v_r<N>)."""
    return [f"{c}{i + 1}" for c in STATE_COORDS for i in range(n_planets)]


def state_index(name: str, n_planets: int) -> int:
    """The index of one planet's coordinate (`x_s1`, `v_r2`, ...) in the 4N state."""
    return STATE_INDEX[name[:3]] * n_planets + int(name[3:]) - 1


def constraint_violation(y: np.ndarray, n_planets: int, atol: float = 1e-9) -> np.ndarray:
    """Rows of `y` (cells, 4N) off the kinematic constraint x_s,i + x_r,i = x_s,j + x_r,j (and
    the same for the velocities), which Eq. (18) conserves: the spread of the planets' sums
    beyond `atol` relative to 1 + the row's largest magnitude. Returns their indices."""
    n = n_planets
    sums_x = y[:, :n] + y[:, 2 * n : 3 * n]
    sums_v = y[:, n : 2 * n] + y[:, 3 * n :]
    scale = 1.0 + np.abs(y).max(axis=1)
    return np.flatnonzero(np.maximum(np.ptp(sums_x, axis=1), np.ptp(sums_v, axis=1)) > atol * scale)


__all__ = [
    "Fate",
    "LABEL_DISPLAY",
    "LABEL_NAMES",
    "MOTION_NAMES",
    "NOT_COMPUTED_LABEL",
    "REASON_NAMES",
    "RESERVED_OFFSET",
    "TRANSIENT_LABEL",
    "STATE_COORDS",
    "STATE_INDEX",
    "UNBOUNDED_LABEL",
    "UNDETERMINED_LABEL",
    "Motion",
    "Reason",
    "attractor_name",
    "constraint_violation",
    "state_index",
    "state_names",
    "stored_codes",
]
