"""Periodic orbits: Newton on the period map over a subspace basis (shooting) with the
Floquet multipliers of the restricted monodromy, the full monodromy, and the minimal period
of a converged orbit."""

from __future__ import annotations

import math

import numpy as np
from numba import literally

from .cache import kernel
from .events import _regimes_from_state
from .layout import N_WS, S_CONVERGED, S_DIVERGED, S_NOT_CONVERGED, n_coefficients
from .linalg import _bounded, _distance, _scale_of, _solve
from .step import _periods


@kernel
def shoot(n, x0, p, g, model, model_lin, basis, locate, max_iter, tol, bound, x_out, mult_out):
    """Periodic orbit of period p (in excitation periods) by Newton on the constraint
    subspace: G(z) = B^T (P^p(x + B z) - x - B z) = 0, the Jacobian B^T M B - I from the
    tangents of the rows of B (the 2(N-1) neutral directions are not unknowns).

    Returns (status, relative residual |P^p(x) - x|_inf / max(1, |x|_inf), iterations);
    on convergence x_out is the fixed point and mult_out (d, 2) the Floquet multipliers
    (real, imaginary) of the restricted monodromy, sorted by decreasing modulus."""
    literally(n)
    nd = 4 * n
    d = basis.shape[0]
    ws = np.empty((N_WS, nd))
    cw = np.empty((3, n_coefficients(n)))
    tan = np.empty((d, nd))
    tan_new = np.empty((d, nd))
    x = x0.copy()
    y = np.empty(nd)
    regime = np.empty(2 * n, dtype=np.int64)
    J = np.empty((d, d))
    rhs = np.empty(d)
    history = np.empty(max_iter + 1)
    res = np.inf
    for it in range(max_iter + 1):
        for q in range(nd):
            y[q] = x[q]
        _regimes_from_state(n, y, model, regime)
        for j in range(d):
            for q in range(nd):
                tan[j, q] = basis[j, q]
        if not _periods(n, y, regime, p, g, model, model_lin, locate, ws, cw, tan, tan_new, bound):
            return S_DIVERGED, np.inf, it
        res = _distance(y, x) / _scale_of(x)
        for i in range(d):
            for j in range(d):
                acc = 0.0
                for q in range(nd):
                    acc += basis[i, q] * tan[j, q]
                J[i, j] = acc
        if res <= tol:
            for q in range(nd):
                x_out[q] = x[q]
            lam = np.linalg.eigvals(J.astype(np.complex128))
            order = np.argsort(-np.abs(lam))
            for i in range(d):
                mult_out[i, 0] = lam[order[i]].real
                mult_out[i, 1] = lam[order[i]].imag
            return S_CONVERGED, res, it
        if it == max_iter or not math.isfinite(res):
            break
        history[it] = res
        if it >= 3 and res > 0.5 * history[it - 2]:
            # Newton converges fast near a regular fixed point; a residual that has not
            # halved in two iterations means no fixed point of this period nearby
            return S_NOT_CONVERGED, res, it
        for i in range(d):
            J[i, i] -= 1.0
            acc = 0.0
            for q in range(nd):
                acc += basis[i, q] * (y[q] - x[q])
            rhs[i] = -acc
        dz = np.empty(d)
        if not _solve(J, rhs, dz):
            return S_NOT_CONVERGED, res, it
        for q in range(nd):
            step = 0.0
            for j in range(d):
                step += dz[j] * basis[j, q]
            x[q] += step
        if not _bounded(x, bound):
            return S_DIVERGED, np.inf, it
    return S_NOT_CONVERGED, res, max_iter


@kernel
def monodromy(n, x0, p, g, model, model_lin, locate, bound, out):
    """Full 4N x 4N monodromy of p periods from x0 (rows of `out`: M e_j), for tests."""
    literally(n)
    nd = 4 * n
    ws = np.empty((N_WS, nd))
    cw = np.empty((3, n_coefficients(n)))
    tan = np.zeros((nd, nd))
    tan_new = np.empty((nd, nd))
    for j in range(nd):
        tan[j, j] = 1.0
    y = x0.copy()
    regime = np.empty(2 * n, dtype=np.int64)
    _regimes_from_state(n, y, model, regime)
    ok = _periods(n, y, regime, p, g, model, model_lin, locate, ws, cw, tan, tan_new, bound)
    out[:, :] = tan
    return ok


@kernel
def shoot_one(n, x0, p, g, model, model_lin, basis, locate, max_iter, tol, bound, x_out, mult_out):
    literally(n)
    return shoot(n, x0, p, g, model, model_lin, basis, locate, max_iter, tol, bound, x_out, mult_out)


@kernel
def monodromy_one(n, x0, p, g, model, model_lin, locate, bound, out):
    literally(n)
    return monodromy(n, x0, p, g, model, model_lin, locate, bound, out)


@kernel
def _minimal_period(n, x_star, p, g, model, model_lin, locate, ws, cw, bound):
    """Smallest q dividing p with P^q(x*) = x* (to 1e-8 relative): Newton on P^p also
    converges to fixed points of P^q, e.g. a period-1 focus that rotates by ~2 pi / p."""
    nd = 4 * n
    y = x_star.copy()
    regime = np.empty(2 * n, dtype=np.int64)
    _regimes_from_state(n, y, model, regime)
    tan = np.empty((0, nd))
    scale = _scale_of(x_star)
    for q in range(1, p):
        if not _periods(n, y, regime, np.int64(1), g, model, model_lin, locate, ws, cw, tan, tan, bound):
            return p
        if p % q == 0 and _distance(y, x_star) <= 1e-8 * scale:
            return q
    return p
