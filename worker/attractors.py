"""Attractors from Poincare points: labels within a scan value, branches across scan values,
bifurcation events and basin metrics. Pure numpy (no I/O); `label_store` applies it to a store.

Tolerances (relative to s = max(1, max |P|) of the two sets compared):
* periodic: same period n and the point sets (the last n Poincare points, phase-shift
  invariant: compared as sets) within PERIODIC_TOL * s in max norm;
* quasi-periodic / chaotic: same motion class and the symmetric mean nearest-neighbour
  distance between the two clouds below CLOUD_TOL times the clouds' RMS spread;
* branches: an attractor at one scan value continues the nearest attractor (same
  distances, chamfer for different periods) at the previous value within BRANCH_TOL * s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PERIODIC_TOL = 1e-4
CLOUD_TOL = 0.5
BRANCH_TOL = 0.25
UNBOUNDED_LABEL = -2
MOTION_PERIODIC, MOTION_UNBOUNDED = 1, 4


@dataclass
class Attractor:
    label: int
    motion: int
    period: int
    points: np.ndarray  # (n, C) canonical points (periodic) or a cloud (R, C)
    cells: int = 0
    dsr: float = float("nan")
    branch: int = -1


def _canonical(points: np.ndarray, period: int) -> np.ndarray:
    pts = points[-period:] if period > 0 else points
    order = np.lexsort(pts.T[::-1])
    return pts[order]


def _set_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Hausdorff distance in max norm between two point sets."""
    d = np.abs(a[:, None, :] - b[None, :, :]).max(axis=2)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def _chamfer(a: np.ndarray, b: np.ndarray) -> float:
    d = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2))
    return float(0.5 * (d.min(axis=1).mean() + d.min(axis=0).mean()))


def _spread(a: np.ndarray) -> float:
    return float(np.sqrt(((a - a.mean(axis=0)) ** 2).sum(axis=1).mean()))


def same_attractor(a: Attractor, points: np.ndarray, motion: int, period: int) -> bool:
    if motion != a.motion or period != a.period:
        return False
    scale = max(1.0, np.abs(a.points).max(), np.abs(points).max())
    if motion == MOTION_PERIODIC:
        return _set_distance(a.points, points) <= PERIODIC_TOL * scale
    spread = max(_spread(a.points), _spread(points), 1e-12)
    return _chamfer(a.points, points) <= CLOUD_TOL * spread


def label_cells(poincare: np.ndarray, period: np.ndarray, motion: np.ndarray,
                dsr: np.ndarray | None = None) -> tuple[np.ndarray, list[Attractor]]:
    """Labels (cells,) and the catalogue of one scan value. poincare: (cells, R, C).

    Cells are visited in the order of their canonical signatures, not their positions, and
    labels are numbered in the order of (motion, period, first canonical point): the result
    does not depend on how the cells are arranged."""
    cells = poincare.shape[0]
    labels = np.full(cells, -1, dtype=np.int32)
    signatures = []
    for c in range(cells):
        if motion[c] == MOTION_UNBOUNDED or not np.isfinite(poincare[c]).all():
            labels[c] = UNBOUNDED_LABEL
            signatures.append(None)
        else:
            signatures.append(_canonical(poincare[c], int(period[c]) if motion[c] == MOTION_PERIODIC else 0))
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
        att.cells = len(members[i])
        labels[members[i]] = new
        if dsr is not None:
            att.dsr = float(np.nanmean(dsr[members[i]]))
        catalogue.append(att)
    return labels, catalogue


def basin_entropy(labels: np.ndarray, box: int = 5) -> tuple[float, float]:
    """Basin entropy S_b and basin boundary entropy S_bb (Daza et al. 2016) of a 2-D label
    map, from boxes of box x box cells (natural log)."""
    nx, ny = labels.shape
    entropies = []
    for i in range(0, nx - box + 1, box):
        for j in range(0, ny - box + 1, box):
            _, counts = np.unique(labels[i : i + box, j : j + box], return_counts=True)
            p = counts / counts.sum()
            entropies.append(float(-(p * np.log(p)).sum()))
    if not entropies:
        return float("nan"), float("nan")
    e = np.array(entropies)
    boundary = e[e > 0]
    return float(e.mean()), float(boundary.mean()) if boundary.size else 0.0


@dataclass
class Event:
    scan_index: int
    kind: str  # complete, incomplete, new-branch, end-of-branch
    branch_from: int
    branch_to: int
    fraction: float  # share of the source basin that changed response


def link_branches(catalogues: list[list[Attractor]], labels: list[np.ndarray]) -> list[Event]:
    """Give every attractor a branch id (matching the nearest attractor at the previous scan
    value) and list the bifurcation events along the scan."""
    events: list[Event] = []
    next_branch = 0
    for att in catalogues[0] if catalogues else []:
        att.branch = next_branch
        next_branch += 1
    for k in range(1, len(catalogues)):
        prev, cur = catalogues[k - 1], catalogues[k]
        claimed: dict[int, tuple[float, Attractor]] = {}
        for att in cur:
            best, dist = None, np.inf
            for p in prev:
                scale = max(1.0, np.abs(att.points).max(), np.abs(p.points).max())
                d = _chamfer(att.points, p.points) / scale
                if d < dist:
                    best, dist = p, d
            if best is not None and dist <= BRANCH_TOL:
                if best.label not in claimed or dist < claimed[best.label][0]:
                    claimed[best.label] = (dist, att)
        for p_label, (_, att) in claimed.items():
            att.branch = prev[p_label].branch
        for att in cur:
            if att.branch < 0:
                att.branch = next_branch
                next_branch += 1
        by_label_prev = {a.label: a for a in prev}
        by_label_cur = {a.label: a for a in cur}
        for p in prev:
            cells = labels[k - 1] == p.label
            after = labels[k][cells]
            successor = claimed.get(p.label, (None, None))[1]
            same = np.zeros(after.shape, dtype=bool)
            if successor is not None and (successor.motion, successor.period) == (p.motion, p.period):
                same = after == successor.label
            changed = 1.0 - same.mean() if after.size else 0.0
            if after.size and changed == 1.0:
                target = by_label_cur.get(int(np.bincount(after[after >= 0]).argmax())) if (after >= 0).any() else None
                events.append(Event(k, "complete", p.branch, target.branch if target else -1, 1.0))
            elif after.size and changed > 0.0:
                moved = after[~same]
                targets = [by_label_cur[t] for t in np.unique(moved) if t in by_label_cur]
                new = [t for t in targets if t.branch not in {a.branch for a in prev}]
                events.append(Event(k, "incomplete", p.branch, new[0].branch if new else
                                    (targets[0].branch if targets else -1), float(changed)))
            if successor is None:
                events.append(Event(k, "end-of-branch", p.branch, -1, float(changed)))
        prev_branches = {a.branch for a in prev}
        for att in cur:
            if att.branch not in prev_branches:
                events.append(Event(k, "new-branch", -1, att.branch, att.cells / max(1, labels[k].size)))
        del by_label_prev
    return events
