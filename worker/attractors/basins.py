"""Basin metrics of a label map."""

from __future__ import annotations

import numpy as np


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
