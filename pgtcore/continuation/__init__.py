"""Continuation of periodic orbits of the period map in one parameter, bifurcations located
and typed along a branch, branch switching at a period doubling, and two-parameter curves of
folds, period doublings and grazings (docs/model.md, "Continuation").

A period-p orbit is a zero of G(z, lam) = B P^p(B^T z; lam) - z, z in the kinematic-constraint
subspace (rows of B, `state_basis`), lam the continued parameter (one Params field, or several
set alike: eps sets eps1 and eps2). The branch is followed by Keller's pseudo-arclength
method: a tangent predictor and a Newton corrector on (G = 0, t . (u - u_k) = ds), so folds
are passed. G_z = B M B^T - I comes from the monodromy M of the variational equations with
saltation (pgtcore._kernel); G_lam by central differences at a fixed step grid, checked
against the branch itself in tests/physics/test_continuation.py.

Events between two accepted points are found by sign changes and located by the corrector
itself (the arclength from the left point is the unknown of a bracketing search), so a
located point is an orbit to the Newton tolerance:

- a multiplier leaving or entering the unit circle: `fold` (real, through +1, where the
  parameter turns), `branch-point` (real, through +1 without a turn: pitchfork, transcritical
  or symmetry breaking), `period-doubling` (real, through -1), `neimark-sacker` (a complex
  pair); the test function is |mu_k| - 1 of the k-th multiplier by modulus;
- `grazing`: the number of crossings of x = +-D of a mesh per cycle changes, the new
  crossings born where an extremum of the mesh coordinate touches the level with zero
  velocity (the evidence: the extremum's distance from the level at the located point);
  `contact-sequence`: a mesh's crossings per cycle keep their numbers but change their
  cyclic order (+D, -D, ...).
"""

from __future__ import annotations

# one module per concept (pseudo-arclength branch, period map, events, contacts, curves, ...);
# the public names are re-exported here, so `from pgtcore.continuation import X` and
# `pgtcore.continuation.X` keep working
from .branch import SETTLE_PERIODS, continue_orbit
from .contacts import LEVEL_EPS, Contacts, contacts_of
from .curves import CURVE_KINDS, Curve, continue_curve
from .events import KINDS, STABILITY_KINDS
from .parameters import ALIASES, CONTINUABLE, targets_of
from .results import Bifurcation, Branch
from .settings import Settings
from .signatures import COMPLEX_TOL, Signature, crossing, signature
from .switching import switch_period_doubling

__all__ = ["ALIASES", "Bifurcation", "Branch", "COMPLEX_TOL", "CONTINUABLE", "CURVE_KINDS", "Contacts", "Curve",
           "KINDS", "LEVEL_EPS", "SETTLE_PERIODS", "STABILITY_KINDS", "Settings", "Signature", "contacts_of",
           "continue_curve", "continue_orbit", "crossing", "signature", "switch_period_doubling", "targets_of"]
