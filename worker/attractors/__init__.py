"""Attractors of a study, one concept per module (after Attractors.jl):

* `catalogue`: what an attractor is and its special labels;
* `matching`: which cells of one scan value share an attractor;
* `continuation`: which attractor at the next scan value continues one at this value
  (Newton from the previous fixed point for periodic orbits, set overlap for clouds);
* `events`: bifurcations along the scan as the paper defines them (complete, incomplete)
  and basin changes, with their types from the Floquet multipliers;
* `basins`: basin entropy and boundary entropy;
* `fates`: the chaotic sets of the cells past their predictability horizon, their exit
  distributions and the basin fractions as t -> infinity.

Pure numpy and pgtcore (no I/O); `worker.run.postprocess` applies them to a store.
"""

from .basins import basin_entropy
from .catalogue import (LABEL_NAMES, MOTION_NAMES, NOT_COMPUTED_LABEL, TRANSIENT_LABEL, UNBOUNDED_LABEL,
                        UNDETERMINED_LABEL, Attractor, Motion, attractor_name)
from .continuation import Continuation, bifurcation_type, continue_orbit, match_continuations
from .events import Event, link_scan
from .fates import ChaoticSet, asymptotic_fractions, fractions_at, resolve_fates, wilson
from .matching import PERIODIC_TOL, label_cells, same_attractor

__all__ = [
    "LABEL_NAMES",
    "MOTION_NAMES",
    "NOT_COMPUTED_LABEL",
    "PERIODIC_TOL",
    "TRANSIENT_LABEL",
    "UNBOUNDED_LABEL",
    "UNDETERMINED_LABEL",
    "Attractor",
    "ChaoticSet",
    "Continuation",
    "Motion",
    "asymptotic_fractions",
    "fractions_at",
    "attractor_name",
    "Event",
    "basin_entropy",
    "bifurcation_type",
    "continue_orbit",
    "label_cells",
    "link_scan",
    "match_continuations",
    "resolve_fates",
    "same_attractor",
    "wilson",
]
