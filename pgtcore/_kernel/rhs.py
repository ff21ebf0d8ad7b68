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


@kernel(inline="always")
def lane_rows(n):
    """Row offsets (in rows of W doubles) of the lane buffer: the state, the four RK4
    stages, a stage argument, the step's end state (4N rows each), the sun and ring mesh
    forces (N each), three sums, the regimes (2N) and the crossing flags (1); and the count."""
    nd = 4 * n
    y = 0
    k1 = nd
    k2 = 2 * nd
    k3 = 3 * nd
    k4 = 4 * nd
    tmp = 5 * nd
    new = 6 * nd
    fs = 7 * nd
    fr = fs + n
    sums = fr + n
    reg = sums + 3
    flag = reg + 2 * n
    return y, k1, k2, k3, k4, tmp, new, fs, fr, sums, reg, flag, flag + 1


@kernel(inline="always")
def _forces_shared(W, B, xo, vo, fo, k, d, z, r):
    """One mesh's force in all W lanes of B in regime r (the scalar `_rhs`'s branch)."""
    if r == 1:
        for lane in range(W):
            B[fo + lane] = k * (B[xo + lane] - d) + z * B[vo + lane]
    elif r == -1:
        for lane in range(W):
            B[fo + lane] = k * (B[xo + lane] + d) + z * B[vo + lane]
    else:
        for lane in range(W):
            B[fo + lane] = 0.0


@kernel(inline="always")
def _rhs_lanes(n, W, B, yr, c, model, regime, shared, outr):
    """`_rhs` for the W lanes of state rows yr.. of B into rows outr..: the same operations
    per lane. Each lane's regimes from B's regime rows, the branches as selects; or, with
    `shared` (a compile-time constant), one regime for every lane (the tangent rows of one
    cell), the branch taken once."""
    _, _, _, _, _, _, _, fsr, frr, sr, rr, _, _ = lane_rows(n)
    d1 = model[P_D1]
    d2 = model[P_D2]
    zs = model[P_ZS]
    zr = model[P_ZR]
    for i in range(n):
        ks = c[C_KS * n + i]
        kr = c[C_KR * n + i]
        if shared:
            _forces_shared(W, B, (yr + i) * W, (yr + n + i) * W, (fsr + i) * W, ks, d1, zs, regime[i])
            _forces_shared(W, B, (yr + 2 * n + i) * W, (yr + 3 * n + i) * W, (frr + i) * W, kr, d2, zr, regime[n + i])
            continue
        for lane in range(W):
            r = B[(rr + i) * W + lane]
            x = B[(yr + i) * W + lane]
            v = B[(yr + n + i) * W + lane]
            drive = ks * (x - d1) + zs * v
            back = ks * (x + d1) + zs * v
            B[(fsr + i) * W + lane] = drive if r == 1.0 else (back if r == -1.0 else 0.0)
            r = B[(rr + n + i) * W + lane]
            x = B[(yr + 2 * n + i) * W + lane]
            v = B[(yr + 3 * n + i) * W + lane]
            drive = kr * (x - d2) + zr * v
            back = kr * (x + d2) + zr * v
            B[(frr + i) * W + lane] = drive if r == 1.0 else (back if r == -1.0 else 0.0)
    for lane in range(W):
        B[sr * W + lane] = 0.0
        B[(sr + 1) * W + lane] = 0.0
        B[(sr + 2) * W + lane] = 0.0
    for i in range(n):
        hs = c[C_HS * n + i]
        h2s = c[C_H2S * n + i]
        hr = c[C_HR * n + i]
        for lane in range(W):
            B[sr * W + lane] += hs * B[(fsr + i) * W + lane]
            B[(sr + 2) * W + lane] += h2s * B[(fsr + i) * W + lane]
            B[(sr + 1) * W + lane] += hr * B[(frr + i) * W + lane]
    cw = c[C_COS * n]
    load_s = model[P_F1] - model[P_A1] * cw
    load_r = model[P_F2] - model[P_A2] * cw
    o_s = model[P_OS]
    o_c = model[P_OC]
    o_p = model[P_OP]
    for lane in range(W):
        s1 = B[sr * W + lane]
        s2 = B[(sr + 1) * W + lane]
        s3 = B[(sr + 2) * W + lane]
        B[sr * W + lane] = load_s - (o_s * s1 + o_c * s2)
        B[(sr + 2) * W + lane] = load_r - (o_c * s3 + o_c * s2)
    for i in range(n):
        hps = c[C_HPS * n + i]
        hpr = c[C_HPR * n + i]
        for lane in range(W):
            planet = o_p * (hps * B[(fsr + i) * W + lane] - hpr * B[(frr + i) * W + lane])
            B[(outr + i) * W + lane] = B[(yr + n + i) * W + lane]
            B[(outr + n + i) * W + lane] = B[sr * W + lane] - planet
            B[(outr + 2 * n + i) * W + lane] = B[(yr + 3 * n + i) * W + lane]
            B[(outr + 3 * n + i) * W + lane] = B[(sr + 2) * W + lane] + planet


@kernel(inline="always")
def rk4_lanes(n, W, B, h, c0, cm, c1, model, regime, shared):
    """One RK4 step of the W lanes of B (the scalar `_rk4`'s operations per lane): the state
    rows to the end-state rows; regimes per lane from B, or `regime` for all (`shared`)."""
    yr, k1, k2, k3, k4, tmp, new, _, _, _, _, _, _ = lane_rows(n)
    m = 4 * n * W
    _rhs_lanes(n, W, B, yr, c0, model, regime, shared, k1)
    for j in range(m):
        B[tmp * W + j] = B[yr * W + j] + 0.5 * h * B[k1 * W + j]
    _rhs_lanes(n, W, B, tmp, cm, model, regime, shared, k2)
    for j in range(m):
        B[tmp * W + j] = B[yr * W + j] + 0.5 * h * B[k2 * W + j]
    _rhs_lanes(n, W, B, tmp, cm, model, regime, shared, k3)
    for j in range(m):
        B[tmp * W + j] = B[yr * W + j] + h * B[k3 * W + j]
    _rhs_lanes(n, W, B, tmp, c1, model, regime, shared, k4)
    for j in range(m):
        B[new * W + j] = B[yr * W + j] + h / 6.0 * (B[k1 * W + j] + 2.0 * B[k2 * W + j] + 2.0 * B[k3 * W + j]
                                                   + B[k4 * W + j])


TANGENT_LANES = 8  # tangent rows of one cell stepped together (Newton's 2N + 2 = 8 for N = 3)


@kernel(inline="always")
def tangent_buffer(n, rows):
    """The lane buffer `_tangent_step` needs for `rows` tangent rows (empty if fewer than
    TANGENT_LANES: they run one by one)."""
    return np.empty(lane_rows(n)[12] * TANGENT_LANES if rows >= TANGENT_LANES else 0)


@kernel
def _tangent_step(n, tan, tan_out, h, c0, cm, c1, regime, model_lin, ws, lanes):
    """RK4 of the tangent rows with the stages of the state's step (exact derivative of
    the step: the right-hand side is affine in the state within a regime). TANGENT_LANES
    rows at a time as the lanes of one `rk4_lanes` (one regime for all: the cell's; `lanes`
    from `tangent_buffer`), the rest one by one: per row the same operations either way."""
    nd = 4 * n
    yr, _, _, _, _, _, new, _, _, _, _, _, _ = lane_rows(n)
    W = TANGENT_LANES
    j0 = 0
    if lanes.shape[0] > 0:
        while j0 + W <= tan.shape[0]:
            for q in range(nd):
                for lane in range(W):
                    lanes[(yr + q) * W + lane] = tan[j0 + lane, q]
            rk4_lanes(n, W, lanes, h, c0, cm, c1, model_lin, regime, True)
            for q in range(nd):
                for lane in range(W):
                    tan_out[j0 + lane, q] = lanes[(new + q) * W + lane]
            j0 += W
    for j in range(j0, tan.shape[0]):
        _rk4(n, tan[j], h, c0, cm, c1, regime, model_lin, ws[W_K1], ws[W_K2], ws[W_K3], ws[W_K4], ws[W_TMP], ws[W_FS],
             ws[W_FR], tan_out[j])
