"""Small dense helpers: bounds, scales and distances of states, projection on a subspace
basis, and Gaussian elimination for the Newton step."""

from __future__ import annotations

import math

import numpy as np

from .cache import kernel


@kernel
def _bounded(y, bound):
    for q in range(y.shape[0]):
        v = y[q]
        if not (abs(v) <= bound):  # also catches NaN
            return False
    return True


@kernel
def _scale_of(y):
    s = 1.0
    for q in range(y.shape[0]):
        a = abs(y[q])
        if a > s:
            s = a
    return s


@kernel
def _distance(a, b):
    d = 0.0
    for q in range(a.shape[0]):
        e = abs(a[q] - b[q])
        if e > d:
            d = e
    return d


@kernel
def _project_on_basis(basis, d):
    """Orthogonal projection onto the span of the orthonormal rows of `basis` (the
    kinematic-constraint subspace, or the planet-symmetric one), renormalised."""
    nd = d.shape[0]
    coef = np.empty(basis.shape[0])
    for r in range(basis.shape[0]):
        acc = 0.0
        for q in range(nd):
            acc += basis[r, q] * d[q]
        coef[r] = acc
    for q in range(nd):
        acc = 0.0
        for r in range(basis.shape[0]):
            acc += coef[r] * basis[r, q]
        d[q] = acc
    norm = 0.0
    for q in range(nd):
        norm += d[q] * d[q]
    norm = math.sqrt(norm)
    if norm > 0.0:
        for q in range(nd):
            d[q] /= norm


@kernel
def _solve(a, b, x):
    """x = a^-1 b by Gaussian elimination with partial pivoting (a, b are overwritten);
    False when a is singular to working precision (a Newton step is then impossible)."""
    m = a.shape[0]
    scale = 0.0
    for i in range(m):
        for j in range(m):
            scale = max(scale, abs(a[i, j]))
    if scale == 0.0 or not math.isfinite(scale):
        return False
    for col in range(m):
        piv = col
        for r in range(col + 1, m):
            if abs(a[r, col]) > abs(a[piv, col]):
                piv = r
        if abs(a[piv, col]) <= 1e-14 * scale:
            return False
        if piv != col:
            for j in range(m):
                a[col, j], a[piv, j] = a[piv, j], a[col, j]
            b[col], b[piv] = b[piv], b[col]
        for r in range(col + 1, m):
            f = a[r, col] / a[col, col]
            for j in range(col, m):
                a[r, j] -= f * a[col, j]
            b[r] -= f * b[col]
    for i in range(m - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, m):
            acc -= a[i, j] * x[j]
        x[i] = acc / a[i, i]
    return True
