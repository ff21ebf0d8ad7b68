"""Quasi-periodic evidence from a long stroboscopic record: a closed invariant curve on which
the map rotates, and its rotation number.

The kernel's test (`_kernel.classify.invariant_curve`) orders a record's points (x_s1, v_s1)
by their angle about the centroid, which needs a curve star-shaped about it in that plane.
Past a Neimark-Sacker point of Table 1 (omega 2.7, eps 0.035) the torus's section is a thin,
bent loop in (x_s1, v_s1): 40 % of the image pairs came out of order there and every cell
stayed undetermined, although the points lie on one closed curve (docs/model.md). Here the
curve is seen in the planes of two of its four leading principal components of the whole
state (each coordinate scaled to unit variance), where a closed curve shows its harmonics as
ellipse-like loops: in one of them the same rotation test holds (measured there: 1 descent
in 1,023 pairs, rotation number 0.655, in the plane of the first two).

The verdict needs all of: the record's points, ordered by their angle about the centroid in
that plane, keep their cyclic order under the map but for at most `DISORDER` of the pairs
(an orientation-preserving circle map: a rotation); the mean radius changes by less than
`RADIUS_DRIFT` between the record's halves (a slowly contracting focus also rotates in
order); and the record does not repeat with a period q <= `LOCKED_Q` (phase-locked: a periodic
orbit, which shooting decides). The rotation number is the mean angle advanced per period
over 2 pi, folded into [0, 1/2] (rho and 1 - rho are one rotation seen from either side). The caller asks it only of records the exponent did not call chaotic.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from . import portable

DISORDER = 0.01  # share of the image pairs allowed out of cyclic order
RADIUS_DRIFT = 0.05  # most relative change of the mean radius between the record's halves
LOCKED_Q = 32  # a record repeating with a period q <= LOCKED_Q (to REPEAT_TOL) is phase-locked
REPEAT_TOL = 1e-6
RECORD = 512  # periods of the record the test is given (the caller integrates them)
PLANES_OF = 4  # the curve is looked at in every plane of two of its leading principal components


@dataclass(frozen=True)
class CurveEvidence:
    """What the record showed: the share of image pairs out of cyclic order, the drift of the
    mean radius between its halves, and the rotation number of the map on the curve."""

    disorder: float
    radius_drift: float
    rotation: float
    repeats: int = 0  # the period q <= LOCKED_Q the record repeats with (phase-locked), 0 if none

    @property
    def closed(self) -> bool:
        return self.disorder <= DISORDER and self.radius_drift < RADIUS_DRIFT

    @property
    def quasiperiodic(self) -> bool:
        return self.closed and self.repeats == 0 and math.isfinite(self.rotation)


def repeats(points: np.ndarray, largest: int = LOCKED_Q, tol: float = REPEAT_TOL) -> int:
    """The smallest q <= largest with |P[k + q] - P[k]| <= tol max(1, |P|) over the record (a
    periodic orbit: the rotation number is then p/q exactly); 0 if none. Testing the rotation
    number against fractions cannot tell: with a record of 512 points every number lies within
    its resolution of some p/q, q <= 32 (0.6552 and 19/29 differ by 4e-5)."""
    scale = max(1.0, float(np.abs(points).max()))
    for q in range(1, min(largest, len(points) // 2) + 1):
        if np.abs(points[q:] - points[:-q]).max() <= tol * scale:
            return q
    return 0


def invariant_curve_evidence(points: np.ndarray) -> CurveEvidence:
    """The rotation evidence of a record of states (periods, coordinates), t = k T."""
    z = np.asarray(points, dtype=float)
    none = CurveEvidence(1.0, math.inf, math.nan)
    if z.ndim != 2 or len(z) < 64 or not np.isfinite(z).all():
        return none
    z = z - z.mean(axis=0)
    spread = z.std(axis=0)
    keep = spread > 1e-12 * max(float(spread.max()), 1e-300)
    if keep.sum() < 2:
        return none
    z = z[:, keep] / spread[keep]
    _, _, vt = np.linalg.svd(z, full_matrices=False)
    components = z @ vt[:PLANES_OF].T
    seen = [_rotation_in(components[:, [i, j]]) for i in range(components.shape[1])
            for j in range(i + 1, components.shape[1])]
    if not seen:
        return none
    best = min(seen, key=lambda e: (not e.closed, e.disorder))
    return dataclasses.replace(best, repeats=repeats(np.asarray(points, dtype=float)))


def _rotation_in(plane: np.ndarray) -> CurveEvidence:
    plane = plane - plane.mean(axis=0)
    angle = portable.arctan2(plane[:, 1], plane[:, 0])
    radius = np.hypot(plane[:, 0], plane[:, 1])
    order = np.argsort(angle[:-1])
    images = angle[1:][order]
    descents = int((np.diff(np.append(images, images[0])) < 0).sum())
    disorder = max(descents - 1, 0) / (len(images) - 1)
    half = len(radius) // 2
    first, second = radius[:half].mean(), radius[half:].mean()
    drift = abs(second - first) / max(first, second, 1e-300)
    rotation = float(np.mod(np.diff(angle), 2 * np.pi).mean() / (2 * np.pi))
    rotation = min(rotation, 1.0 - rotation)  # in [0, 1/2]: a plane's orientation is arbitrary
    return CurveEvidence(float(disorder), float(drift), rotation)


__all__ = ["CurveEvidence", "RECORD", "invariant_curve_evidence", "repeats"]
