"""The words every layer uses for a cell: its motion class, why it is undetermined, the
reserved attractor labels, the response codes of a map, and the layout of the 4N state with
its kinematic constraint. Defined once here (numpy only, nothing of the project) and imported
everywhere; the Numba kernel (`_kernel/layout.py`) keeps plain int constants derived from these, and
`api/` (which imports nothing of the project) keeps copies that a test holds equal
(tests/physics/test_vocabulary.py): the store writes the code tables into its attrs
(`motion_codes`, `reason_codes`) and `api.views` reads them from there. The page is given
the names in the answers it loads (a catalogue record's `name`, a trajectory's `evidence`).

Two forms, side by side here and nowhere else. Stored names are the members' lower-case
names (`quasiperiodic`, `chaotic`, ...: `stored_codes`): the stores written so far carry
them, so they do not change. Every other name, in JSON answers, figures, the page and the
paper, is the reader's: `attractor_name` (P3, quasi-periodic, chaotic), `MOTION_NAMES`,
`LABEL_NAMES` (transient chaotic set, undetermined, ...) and `name_of_response`.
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
               TRANSIENT_LABEL: "transient chaotic set"}
RESERVED_OFFSET = -TRANSIENT_LABEL  # label + RESERVED_OFFSET >= 0 for every label, reserved ones first

# The response of a cell where studies or a map's cells are compared by class, not by label:
# period n >= 1 as itself, the reserved labels -1..-3 as their codes, and codes of their own
# for the classes without a label of their own (labels number attractors, a response names
# a class): among responses -4 is quasi-periodic, so a cell on TRANSIENT_LABEL is TRANSIENT_RESPONSE.
QUASIPERIODIC_RESPONSE = -4
CHAOTIC_RESPONSE = -5
TRANSIENT_RESPONSE = -6
RESPONSE_NAMES = {QUASIPERIODIC_RESPONSE: MOTION_NAMES[Motion.QUASIPERIODIC],
                  CHAOTIC_RESPONSE: MOTION_NAMES[Motion.CHAOTIC],
                  UNDETERMINED_LABEL: LABEL_NAMES[UNDETERMINED_LABEL], UNBOUNDED_LABEL: LABEL_NAMES[UNBOUNDED_LABEL],
                  NOT_COMPUTED_LABEL: LABEL_NAMES[NOT_COMPUTED_LABEL], TRANSIENT_RESPONSE: LABEL_NAMES[TRANSIENT_LABEL]}
# the order of the classes after the periods in a legend or a table of responses
RESPONSE_ORDER = (QUASIPERIODIC_RESPONSE, CHAOTIC_RESPONSE, UNDETERMINED_LABEL, UNBOUNDED_LABEL, NOT_COMPUTED_LABEL,
                  TRANSIENT_RESPONSE)
RESPONSE_OF_LABEL = {NOT_COMPUTED_LABEL: NOT_COMPUTED_LABEL, UNBOUNDED_LABEL: UNBOUNDED_LABEL,
                     UNDETERMINED_LABEL: UNDETERMINED_LABEL, TRANSIENT_LABEL: TRANSIENT_RESPONSE}
RESPONSE_OF_MOTION = {Motion.UNDETERMINED: UNDETERMINED_LABEL, Motion.UNBOUNDED: UNBOUNDED_LABEL,
                      Motion.QUASIPERIODIC: QUASIPERIODIC_RESPONSE, Motion.CHAOTIC: CHAOTIC_RESPONSE}


def stored_codes(codes: type[IntEnum]) -> dict[str, str]:
    """A code table as the store writes it into its attrs: {"0": "undetermined", ...}."""
    return {str(int(c)): c.name.lower() for c in codes}


def attractor_name(motion: int, period: int) -> str:
    """The short name of an attractor: P<n> for a periodic orbit, else its motion's display name."""
    if motion == Motion.PERIODIC:
        return f"P{period}"
    return MOTION_NAMES.get(motion, "?")  # type: ignore[call-overload]


def response_code(motion: int, period: int) -> int:
    """The response code of a cell or an attractor of class `motion` (period n for a periodic one)."""
    if motion == Motion.PERIODIC:
        return int(period)
    return RESPONSE_OF_MOTION.get(motion, NOT_COMPUTED_LABEL)  # type: ignore[call-overload]


def name_of_response(code: int) -> str:
    """The name of a response code: P<n> for a period n >= 1, else its class's (RESPONSE_NAMES)."""
    return attractor_name(Motion.PERIODIC, int(code)) if code >= 1 else RESPONSE_NAMES.get(int(code), "?")


def response_of_name(name: str) -> int | None:
    """The response code a `name_of_response` names (None for a name that is none of them)."""
    codes = {n: c for c, n in RESPONSE_NAMES.items()}
    if name in codes:
        return codes[name]
    periodic = attractor_name(Motion.PERIODIC, 0)[:-1]  # the prefix of a period's name
    n = name[len(periodic):]
    return int(n) if name.startswith(periodic) and n.isdigit() and int(n) >= 1 else None


def response_rank(code: int) -> tuple[int, int]:
    """The order of response codes in a legend: the periods by n, then RESPONSE_ORDER."""
    return (0, int(code)) if code >= 1 else (1, RESPONSE_ORDER.index(int(code)))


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
    "LABEL_NAMES",
    "MOTION_NAMES",
    "NOT_COMPUTED_LABEL",
    "REASON_NAMES",
    "CHAOTIC_RESPONSE",
    "QUASIPERIODIC_RESPONSE",
    "RESERVED_OFFSET",
    "RESPONSE_NAMES",
    "RESPONSE_OF_LABEL",
    "RESPONSE_OF_MOTION",
    "RESPONSE_ORDER",
    "TRANSIENT_RESPONSE",
    "TRANSIENT_LABEL",
    "STATE_COORDS",
    "STATE_INDEX",
    "UNBOUNDED_LABEL",
    "UNDETERMINED_LABEL",
    "Motion",
    "Reason",
    "attractor_name",
    "constraint_violation",
    "response_code",
    "name_of_response",
    "response_of_name",
    "response_rank",
    "state_index",
    "state_names",
    "stored_codes",
]
