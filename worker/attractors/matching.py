"""Which cells of one scan value share an attractor.

Periodic cells carry the points of a converged orbit (Newton residual <= 1e-10), so two
cells share a periodic attractor when they have the same period and the same cycle up to
its phase shift (compared as point sets) within PERIODIC_TOL * s, s = max(1, max |P|):
1e-6 leaves room for the fixed point's error residual / |1 - mu| with a multiplier mu as
close as 1e-4 to the unit circle. Chaotic and quasi-periodic cells share an attractor when
their clouds overlap at the record's resolution: same class and a symmetric mean
nearest-neighbour distance below CLOUD_TOL times the clouds' RMS spread. Undetermined cells
are no attractor: they get UNDETERMINED_LABEL.
"""

from __future__ import annotations

import numpy as np

from pgtcore.vocabulary import Motion

from .catalogue import UNBOUNDED_LABEL, UNDETERMINED_LABEL, Attractor

PERIODIC_TOL = 1e-6
CLOUD_TOL = 0.5


def canonical(points: np.ndarray, period: int) -> np.ndarray:
    """The last `period` points sorted lexicographically (phase-shift invariant), or the
    whole cloud for a non-periodic cell."""
    pts = points[-period:] if period > 0 else points
    order = np.lexsort(pts.T[::-1])
    return pts[order]


def set_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Hausdorff distance in max norm between two point sets."""
    d = np.abs(a[:, None, :] - b[None, :, :]).max(axis=2)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def chamfer(a: np.ndarray, b: np.ndarray) -> float:
    d = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2))
    return float(0.5 * (d.min(axis=1).mean() + d.min(axis=0).mean()))


def spread(a: np.ndarray) -> float:
    return float(np.sqrt(((a - a.mean(axis=0)) ** 2).sum(axis=1).mean()))


def same_orbit(a: np.ndarray, b: np.ndarray, tol: float = PERIODIC_TOL) -> bool:
    """Two canonical cycles (same period) are one orbit."""
    if a.shape != b.shape:
        return False
    scale = max(1.0, float(np.abs(a).max()), float(np.abs(b).max()))
    return set_distance(a, b) <= tol * scale


def same_attractor(a: Attractor, points: np.ndarray, motion: int, period: int) -> bool:
    if motion != a.motion or period != a.period:
        return False
    if motion == Motion.PERIODIC:
        return same_orbit(a.points, points)
    width = max(spread(a.points), spread(points), 1e-12)
    return chamfer(a.points, points) <= CLOUD_TOL * width


def label_cells(poincare: np.ndarray, period: np.ndarray, motion: np.ndarray, dsr: np.ndarray | None = None,
                states: np.ndarray | None = None, multipliers: np.ndarray | None = None,
                grazing: np.ndarray | None = None, lyapunov: np.ndarray | None = None,
                ) -> tuple[np.ndarray, list[Attractor]]:
    """Labels (cells,) and the catalogue of one scan value. poincare: (cells, R, C).

    Cells are visited in the order of their canonical signatures, not their positions, and
    labels are numbered in the order of (motion, period, first canonical point): the result
    does not depend on how the cells are arranged."""
    cells = poincare.shape[0]
    labels = np.full(cells, -1, dtype=np.int32)
    signatures: list[np.ndarray | None] = []
    for c in range(cells):
        if motion[c] == Motion.UNBOUNDED or not np.isfinite(poincare[c]).all():
            labels[c] = UNBOUNDED_LABEL if motion[c] == Motion.UNBOUNDED else UNDETERMINED_LABEL
            signatures.append(None)
        elif motion[c] == Motion.UNDETERMINED or motion[c] < 0:
            labels[c] = UNDETERMINED_LABEL
            signatures.append(None)
        else:
            signatures.append(canonical(poincare[c], int(period[c]) if motion[c] == Motion.PERIODIC else 0))
    keyed = [c for c in range(cells) if signatures[c] is not None]
    keyed.sort(key=lambda c: (int(motion[c]), int(period[c]), tuple(np.round(signatures[c][0], 9)),
                              tuple(np.round(signatures[c].mean(axis=0), 9))))
    found: list[Attractor] = []
    members: list[list[int]] = []
    for c in keyed:
        for i, att in enumerate(found):
            if same_attractor(att, signatures[c], int(motion[c]), int(period[c])):
                members[i].append(c)
                break
        else:
            found.append(Attractor(-1, int(motion[c]), int(period[c]), signatures[c]))
            members.append([c])
    order = sorted(range(len(found)), key=lambda i: (found[i].motion, found[i].period,
                                                      tuple(np.round(found[i].points[0], 6))))
    catalogue = []
    for new, i in enumerate(order):
        att = found[i]
        att.label = new
        cells_i = members[i]
        att.cells = len(cells_i)
        labels[cells_i] = new
        first = min(cells_i)  # representative: independent of the visiting order
        if dsr is not None:
            att.dsr = float(np.nanmean(dsr[cells_i]))
        if states is not None:
            att.state = np.asarray(states[first], dtype=float)
        if multipliers is not None:
            att.multipliers = np.asarray(multipliers[first])
            att.multipliers = att.multipliers[np.isfinite(att.multipliers)]
        if grazing is not None:
            att.grazing = bool(np.any(grazing[cells_i]))
        if lyapunov is not None:
            att.lyapunov = float(np.nanmean(lyapunov[cells_i]))
        catalogue.append(att)
    return labels, catalogue
