"""The right-hand side: the time-dependent mesh coefficients from their Chebyshev tables,
the equations of motion within a fixed contact regime, and RK4 on them (for the state and,
with the same stages, for its tangents).

Inside a regime the right-hand side is affine in the state, f = A(t, regime) y + b(t): the
tangent dynamics A v is `_rhs` evaluated with a model vector whose constant terms (loads,
excitation, backlash offsets) are zero (`model_lin`). RK4 applied to the tangents with the
same stages is then exactly the derivative of the RK4 step."""

from __future__ import annotations

import math

import numpy as np
from numba import literally

from .cache import kernel
from .layout import (C_COS, C_H2S, C_HPR, C_HPS, C_HR, C_HS, C_KR, C_KS, P_A1, P_A2, P_D1, P_D2, P_F1, P_F2, P_MUR,
                     P_MUS, P_OC, P_OP, P_OS, P_ZR, P_ZS, W_FR, W_FS, W_K1, W_K2, W_K3, W_K4, W_TMP)


@kernel
def _chebval(u, c):
    b0 = 0.0
    b1 = 0.0
    u2 = 2.0 * u
    for j in range(c.shape[0] - 1, 0, -1):
        b0, b1 = c[j] + u2 * b0 - b1, b0
    return c[0] + u * b0 - b1


@kernel(inline="always")
def _copy_in_phase(n, m, piece, wrap, offsets, out):
    """If an earlier mesh of m's kind sits on the same piece at the same phase (in-phase
    planets), copy its coefficients to m's (the same numbers its series would give) and
    return True."""
    lo = 0 if m < n else n
    for m2 in range(lo, m):
        if piece[m2] == piece[m] and offsets[m2] == offsets[m] and wrap[m2] == wrap[m]:
            i, i2 = m - lo, m2 - lo
            if m < n:
                out[C_KS * n + i] = out[C_KS * n + i2]
                out[C_HS * n + i] = out[C_HS * n + i2]
                out[C_HPS * n + i] = out[C_HPS * n + i2]
                out[C_H2S * n + i] = out[C_H2S * n + i2]
            else:
                out[C_KR * n + i] = out[C_KR * n + i2]
                out[C_HR * n + i] = out[C_HR * n + i2]
                out[C_HPR * n + i] = out[C_HPR * n + i2]
            return True
    return False


@kernel
def coefficients_at(n, tau, piece, wrap, breaks, coeffs, offsets, model, out):
    """Fill c at period fraction `tau` for a step whose meshes sit on pieces `piece`."""
    literally(n)
    mus = model[P_MUS]
    mur = model[P_MUR]
    for m in range(2 * n):
        t = 0 if m < n else 1
        j = piece[m]
        if _copy_in_phase(n, m, piece, wrap, offsets, out):
            continue
        lo = breaks[t, j]
        hi = breaks[t, j + 1]
        phase = tau + offsets[m] - wrap[m]
        u = 2.0 * (phase - lo) / (hi - lo) - 1.0
        cc = coeffs[t, j]
        if t == 0:
            i = m
            out[C_KS * n + i] = _chebval(u, cc[0])
            out[C_HS * n + i] = 1.0 + mus * _chebval(u, cc[1])
            out[C_HPS * n + i] = 1.0 + mus * _chebval(u, cc[2])
            out[C_H2S * n + i] = 1.0 + mus * _chebval(u, cc[3])
        else:
            i = m - n
            out[C_KR * n + i] = _chebval(u, cc[0])
            out[C_HR * n + i] = 1.0 + mur * _chebval(u, cc[1])
            out[C_HPR * n + i] = 1.0 + mur * _chebval(u, cc[2])
    out[C_COS * n] = math.cos(2.0 * math.pi * tau)


@kernel
def coefficient_table(n, grid_tau0, grid_dtau, grid_piece, grid_wrap, breaks, coeffs, offsets, model, ncoef):
    literally(n)
    n_steps = grid_tau0.shape[0]
    table = np.empty((n_steps, 3, ncoef))
    for s in range(n_steps):
        a = grid_tau0[s]
        b = a + grid_dtau[s]
        coefficients_at(n, a, grid_piece[s], grid_wrap[s], breaks, coeffs, offsets, model, table[s, 0])
        coefficients_at(n, 0.5 * (a + b), grid_piece[s], grid_wrap[s], breaks, coeffs, offsets, model, table[s, 1])
        coefficients_at(n, b, grid_piece[s], grid_wrap[s], breaks, coeffs, offsets, model, table[s, 2])
    return table


@kernel(inline="always")
def _rhs(n, y, c, regime, model, fs, fr, out):
    d1 = model[P_D1]
    d2 = model[P_D2]
    zs = model[P_ZS]
    zr = model[P_ZR]
    for i in range(n):
        r = regime[i]
        if r == 1:
            fs[i] = c[C_KS * n + i] * (y[i] - d1) + zs * y[n + i]
        elif r == -1:
            fs[i] = c[C_KS * n + i] * (y[i] + d1) + zs * y[n + i]
        else:
            fs[i] = 0.0
        r = regime[n + i]
        if r == 1:
            fr[i] = c[C_KR * n + i] * (y[2 * n + i] - d2) + zr * y[3 * n + i]
        elif r == -1:
            fr[i] = c[C_KR * n + i] * (y[2 * n + i] + d2) + zr * y[3 * n + i]
        else:
            fr[i] = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    for i in range(n):
        s1 += c[C_HS * n + i] * fs[i]
        s3 += c[C_H2S * n + i] * fs[i]
        s2 += c[C_HR * n + i] * fr[i]
    cw = c[C_COS * n]
    base_s = model[P_F1] - model[P_A1] * cw - (model[P_OS] * s1 + model[P_OC] * s2)
    base_r = model[P_F2] - model[P_A2] * cw - (model[P_OC] * s3 + model[P_OC] * s2)
    op = model[P_OP]
    for i in range(n):
        planet = op * (c[C_HPS * n + i] * fs[i] - c[C_HPR * n + i] * fr[i])
        out[i] = y[n + i]
        out[n + i] = base_s - planet
        out[C_HS * n + i] = y[3 * n + i]
        out[C_HPS * n + i] = base_r + planet


@kernel(inline="always")
def _rk4(n, y, h, c0, cm, c1, regime, model, k1, k2, k3, k4, tmp, fs, fr, out):
    nd = 4 * n
    _rhs(n, y, c0, regime, model, fs, fr, k1)
    for q in range(nd):
        tmp[q] = y[q] + 0.5 * h * k1[q]
    _rhs(n, tmp, cm, regime, model, fs, fr, k2)
    for q in range(nd):
        tmp[q] = y[q] + 0.5 * h * k2[q]
    _rhs(n, tmp, cm, regime, model, fs, fr, k3)
    for q in range(nd):
        tmp[q] = y[q] + h * k3[q]
    _rhs(n, tmp, c1, regime, model, fs, fr, k4)
    for q in range(nd):
        out[q] = y[q] + h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q])


@kernel
def _tangent_step(n, tan, tan_out, h, c0, cm, c1, regime, model_lin, ws):
    """RK4 of the tangent rows with the stages of the state's step (exact derivative of
    the step: the right-hand side is affine in the state within a regime)."""
    for j in range(tan.shape[0]):
        _rk4(n, tan[j], h, c0, cm, c1, regime, model_lin, ws[W_K1], ws[W_K2], ws[W_K3], ws[W_K4], ws[W_TMP], ws[W_FS], ws[W_FR], tan_out[j])
