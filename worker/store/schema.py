"""What a study store holds: its format version, the cell variables (dtype, extra dims,
fill value, description), the names of its bookkeeping objects, and the CF attributes of its
variables."""

from __future__ import annotations

from importlib import metadata

import numpy as np

import pgtcore
from pgtcore.vocabulary import stored_codes

from api import views


CELL_DIMS = ("scan", "x", "y")
# 6: the period a cell was judged past its horizon at (fate_entry), escape rates per chaotic set;
# 5: fates past the predictability horizon (fate, horizon, chaos_box, exit_label, fate tables);
# 4: the store in the study's names with CF attrs (cells as in 3); 3: staged chaos verdicts, escape rates;
# 2: shooting classification, multipliers, sections; 1: fixed transient
FORMAT_VERSION = 6
SAME_CELLS: dict[int, str] = {}  # older formats whose cells are computed as now: `pgt migrate` renames them
FLAGGED = {"motion": "motion_codes", "reason": "reason_codes", "fate": "fate_codes"}  # cell variables with a code table
SECTION_FIELDS = ("section", "period", "phase", "v_s1")
POSTPROCESSED = {"label", "exit_label"}  # cell variables written after the blocks, not by them
CHECKSUMS = "checksums.json"  # the seal of a finished study: its blocks and its other objects' checksums
CREATING = ".creating-"  # suffix of the sibling folder a local store is laid out in (StudyStore.create)
FINISHED_EVIDENCE = "attractor_scan"  # written by the labelling only, after every block (StudyStore.finished)
LIVE = "live"  # live progress of work under way (StoreProgress.write_live): not data, never sealed

# name: (dtype, extra dims, fill value, description)
CELL_VARIABLES: dict[str, tuple[str, tuple[str, ...], object, str]] = {
    "poincare": ("f8", ("record", "coord"), np.nan,
                 "stroboscopic Poincare points, t = k T (Eq. 38); the converged orbit's points if periodic"),
    "final_state": ("f8", ("state",), np.nan, "state at the end of the record (on the orbit if periodic)"),
    "period": ("i2", (), -1, "n of a period-n response, 0 if not periodic, -1 not computed"),
    "motion": ("i1", (), -1, "pgtcore.Motion code, -1 not computed"),
    "reason": ("i1", (), -1, "pgtcore.Reason: why a cell is undetermined (0 otherwise)"),
    "lyapunov": ("f8", (), np.nan, "largest Lyapunov exponent per unit time (from the multipliers if periodic)"),
    "lyapunov_err": ("f8", (), np.nan, "standard error of the exponent over the record (8 blocks)"),
    "multiplier_re": ("f8", ("multiplier",), np.nan, "Floquet multipliers, real part, by decreasing modulus"),
    "multiplier_im": ("f8", ("multiplier",), np.nan, "Floquet multipliers, imaginary part"),
    "spectral_radius": ("f8", (), np.nan, "largest |Floquet multiplier| of the periodic orbit"),
    "residual": ("f8", (), np.nan, "Newton residual |P^p(x) - x| / max(1, |x|) of the orbit"),
    "orbit_distance": ("f4", (), np.nan, "relative distance of the cell from its orbit when assigned"),
    "captured": ("bool", (), False, "assigned through an orbit an earlier cell of the block had found"),
    "dsr": ("f8", (), np.nan, "dynamic stability rate of mesh s1 (Eq. 45), over the orbit's cycle if periodic"),
    "dir": ("f8", (), np.nan, "dynamic instability rate of mesh s1 (Eq. 42)"),
    "bdir": ("f8", (), np.nan, "back-side dynamic instability rate of mesh s1 (Eq. 46)"),
    "dsr_mesh": ("f4", ("mesh",), np.nan, "DSR of every mesh (s1..sN, r1..rN)"),
    "dir_mesh": ("f4", ("mesh",), np.nan, "DIR of every mesh"),
    "bdir_mesh": ("f4", ("mesh",), np.nan, "BDIR of every mesh"),
    "separation": ("bool", (), False, "time spent with |x_s1| < D1 (Pi_s crossed)"),
    "backside": ("bool", (), False, "time spent with x_s1 <= -D1 (Pi_b crossed)"),
    "n_separation": ("i4", (), -1, "crossings of Pi_s over the record (one orbit cycle if periodic)"),
    "n_backside": ("i4", (), -1, "crossings of Pi_b over the record (one orbit cycle if periodic)"),
    "sections": ("f4", ("section", "section_field"), np.nan,
                 "crossings of Pi_s (+1) / Pi_b (-1): section, period in the record, phase t/T, v_s1"),
    "xs1_min": ("f8", (), np.nan, "minimum of x_s1 over the record"),
    "xs1_max": ("f8", (), np.nan, "maximum of x_s1 over the record"),
    "graze_distance": ("f4", (), np.nan, "closest interior extremum of x_s1 to +-D1"),
    "grazing": ("bool", (), False, "periodic orbit whose extremum of x_s1 touches +-D1"),
    "transient_periods": ("i4", (), -1, "periods integrated: the capture time of a periodic cell (its transient), else the time of final_state (the end of the last record)"),
    "record_periods": ("i4", (), -1, "periods the rates are taken over (the cycle if periodic)"),
    "steps": ("i8", (), -1, "RK4 steps spent on the cell (tangent integrations included)"),
    "fate": ("i1", (), -1, "how the cell's asymptotic fate is known (fate_codes): predictable, its own label; "
             "followed or stopped past its predictability horizon on a chaotic set, the set's exit distribution"),
    "horizon": ("f4", (), np.nan, "predictability horizon ln(1/eps_machine) / lambda_lo on the chaotic set, from the "
                "cell's record (NaN: never chaotic)"),
    "invariant": ("i1", (), -1, "1: a periodic cell on the planet-symmetric invariant subspace, stable within it "
                  "but not to planet-asymmetric perturbations (its multipliers, in the whole space, say how unstable)"),
    "rotation": ("f8", (), np.nan, "rotation number of the map on a quasi-periodic cell's invariant curve "
                 "(pgtcore.torus; NaN otherwise)"),
    "chaos_onset": ("i4", (), -1, "start of the cell's first chaotic record (-1: none)"),
    "fate_entry": ("i4", (), -1, "period at which the cell was judged past its predictability horizon (-1: never): "
                   "a stopped cell stops there, a followed cell's time at risk of escape starts there"),
    "chaos_box": ("f4", ("box",), np.nan, "box [x_min, x_max, v_min, v_max] of the cell's chaotic record in the "
                  "section (x_s1, v_s1) when it passed its horizon: tells the chaotic sets apart"),
    "label": ("i4", (), -1, "attractor label within the scan value, -4 a chaotic transient past its horizon "
              "(fate: its set's exit distribution), -1 before labelling"),
    "exit_label": ("i4", (), -1, "where a cell followed past its horizon went (one draw of its set's exit "
                   "distribution): the attractor label, -2 unbounded, -3 still on the set at the budget; -1 otherwise"),
}


def code_version() -> str:
    try:
        return metadata.version("pgt-study")
    except metadata.PackageNotFoundError:
        return "unknown"


INDEX_COORDS = {"record": "recorded forcing period after the transient (t = k T)",
                "multiplier": "Floquet multiplier, by decreasing modulus", "section": "crossing of a section, in time order",
                "point": "point of the attractor's cycle or cloud", "attractor": "row of the attractor catalogue",
                "event": "row of the event table"}
UNITS = {"poincare": "D0", "final_state": "D0", "lyapunov": "1/time", "lyapunov_err": "1/time",
         "xs1_min": "D0", "xs1_max": "D0", "graze_distance": "D0", "transient_periods": "period",
         "record_periods": "period", "dsr": "1", "dir": "1", "bdir": "1", "dsr_mesh": "1", "dir_mesh": "1",
         "bdir_mesh": "1"}


def variable_attrs(name: str, doc: str) -> dict:
    """CF attributes of a stored variable: long_name (its one-line description), units
    where it has any (D0: the reference length of the dimensionless model), the code table
    of motion / reason / label as flag_values and flag_meanings."""
    attrs: dict = {"description": doc, "long_name": doc}
    if name in UNITS:
        attrs["units"] = UNITS[name]
    if name in FLAGGED:
        attrs.update(views.flags({**stored_codes(getattr(pgtcore, name.capitalize())),
                                    pgtcore.NOT_COMPUTED_LABEL: pgtcore.LABEL_NAMES[pgtcore.NOT_COMPUTED_LABEL]}))
    if name == "label":
        attrs.update(views.flags(views.RESERVED_LABELS))
    return attrs


def zarr_attrs(attrs: dict) -> dict:
    """Attributes as zarr stores them (JSON: arrays as lists)."""
    return {k: v.tolist() if isinstance(v, np.ndarray) else v.item() if isinstance(v, np.generic) else v
            for k, v in attrs.items()}


def _jsonable(d: dict) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
