"""Numba kernels: RK4 on a switching-aligned grid with event location at x = +-D.

State layout (4N): [x_s1..x_sN, v_s1..v_sN, x_r1..x_rN, v_r1..v_rN]. Mesh m = 0..N-1 are
the sun-planet meshes (coordinate x_s,m), m = N..2N-1 the planet-ring meshes. A mesh's
contact regime is +1 drive side, 0 separated, -1 back side; it is held fixed over a step
and switched only at a located crossing, so the right-hand side is smooth inside a step.

Time-dependent coefficients, vector c (7N + 1):
  c[0:N] k_s,i  c[N:2N] k_r,i  c[2N:3N] h_s,i  c[3N:4N] h_ps,i  c[4N:5N] h_2s,i
  c[5N:6N] h_r,i  c[6N:7N] h_pr,i  c[7N] cos(w t)
"""

from __future__ import annotations

import math

import numpy as np
from numba import literally, njit, prange

# model scalar vector indices
P_N, P_OS, P_OP, P_OC, P_F1, P_F2, P_A1, P_A2, P_D1, P_D2, P_ZS, P_ZR, P_T, P_MUS, P_MUR, P_BOUND = range(16)
N_MODEL = 16

# regime-time columns
DRIVE, GAP, BACK = 0, 1, 2

# motion codes (mirrored by pgtcore.motion.Motion)
M_UNDETERMINED, M_PERIODIC, M_QUASIPERIODIC, M_CHAOTIC, M_UNBOUNDED = 0, 1, 2, 3, 4

MAX_EVENTS_PER_STEP = 64
_fast = dict(nogil=True, cache=True, fastmath=False, error_model="numpy")


@njit(**_fast)
def _chebval(u, c):
    b0 = 0.0
    b1 = 0.0
    u2 = 2.0 * u
    for j in range(c.shape[0] - 1, 0, -1):
        b0, b1 = c[j] + u2 * b0 - b1, b0
    return c[0] + u * b0 - b1


@njit(**_fast)
def coefficients_at(n, tau, piece, wrap, breaks, coeffs, offsets, model, out):
    """Fill c at period fraction `tau` for a step whose meshes sit on pieces `piece`."""
    literally(n)
    mus = model[P_MUS]
    mur = model[P_MUR]
    for m in range(2 * n):
        t = 0 if m < n else 1
        j = piece[m]
        lo = breaks[t, j]
        hi = breaks[t, j + 1]
        phase = tau + offsets[m] - wrap[m]
        u = 2.0 * (phase - lo) / (hi - lo) - 1.0
        cc = coeffs[t, j]
        if t == 0:
            i = m
            out[i] = _chebval(u, cc[0])
            out[2 * n + i] = 1.0 + mus * _chebval(u, cc[1])
            out[3 * n + i] = 1.0 + mus * _chebval(u, cc[2])
            out[4 * n + i] = 1.0 + mus * _chebval(u, cc[3])
        else:
            i = m - n
            out[n + i] = _chebval(u, cc[0])
            out[5 * n + i] = 1.0 + mur * _chebval(u, cc[1])
            out[6 * n + i] = 1.0 + mur * _chebval(u, cc[2])
    out[7 * n] = math.cos(2.0 * math.pi * tau)


@njit(inline="always", **_fast)
def _rhs(n, y, c, regime, model, fs, fr, out):
    d1 = model[P_D1]
    d2 = model[P_D2]
    zs = model[P_ZS]
    zr = model[P_ZR]
    for i in range(n):
        r = regime[i]
        if r == 1:
            fs[i] = c[i] * (y[i] - d1) + zs * y[n + i]
        elif r == -1:
            fs[i] = c[i] * (y[i] + d1) + zs * y[n + i]
        else:
            fs[i] = 0.0
        r = regime[n + i]
        if r == 1:
            fr[i] = c[n + i] * (y[2 * n + i] - d2) + zr * y[3 * n + i]
        elif r == -1:
            fr[i] = c[n + i] * (y[2 * n + i] + d2) + zr * y[3 * n + i]
        else:
            fr[i] = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    for i in range(n):
        s1 += c[2 * n + i] * fs[i]
        s3 += c[4 * n + i] * fs[i]
        s2 += c[5 * n + i] * fr[i]
    cw = c[7 * n]
    base_s = model[P_F1] - model[P_A1] * cw - (model[P_OS] * s1 + model[P_OC] * s2)
    base_r = model[P_F2] - model[P_A2] * cw - (model[P_OC] * s3 + model[P_OC] * s2)
    op = model[P_OP]
    for i in range(n):
        planet = op * (c[3 * n + i] * fs[i] - c[6 * n + i] * fr[i])
        out[i] = y[n + i]
        out[n + i] = base_s - planet
        out[2 * n + i] = y[3 * n + i]
        out[3 * n + i] = base_r + planet


@njit(inline="always", **_fast)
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


@njit(**_fast)
def _hermite(x0, v0, x1, v1, h, th):
    th2 = th * th
    th3 = th2 * th
    return (
        (2 * th3 - 3 * th2 + 1) * x0
        + (th3 - 2 * th2 + th) * h * v0
        + (-2 * th3 + 3 * th2) * x1
        + (th3 - th2) * h * v1
    )


@njit(**_fast)
def _first_crossing(x0, v0, x1, v1, h, level):
    """First theta in [0, 1] where the cubic Hermite interpolant of x crosses `level`
    towards the side of x1. A start already on x1's side gives 0: the regime is stale by
    a round-off-sized overshoot of the previous event and switches at once."""
    g_prev = x0 - level
    g_end = x1 - level
    if g_prev == 0.0 or (g_prev > 0.0) == (g_end > 0.0):
        return 0.0
    th_prev = 0.0
    n_scan = 8
    for k in range(1, n_scan + 1):
        th = k / n_scan
        g = _hermite(x0, v0, x1, v1, h, th) - level
        if g == 0.0:
            return th
        if (g > 0.0) != (g_prev > 0.0) and g_prev != 0.0:
            a, b, ga, gb = th_prev, th, g_prev, g
            for _ in range(100):  # Illinois
                m = b - gb * (b - a) / (gb - ga)
                gm = _hermite(x0, v0, x1, v1, h, m) - level
                if gm == 0.0 or abs(b - a) < 1e-15:
                    return m
                if (gm > 0.0) == (gb > 0.0):
                    ga *= 0.5
                else:
                    a, ga = b, gb
                b, gb = m, gm
                if abs(b - a) < 1e-15:
                    break
            return b
        g_prev = g
        th_prev = th
    return 1.0


@njit(**_fast)
def _regime_of(x, d):
    if x >= d:
        return 1
    if x <= -d:
        return -1
    return 0


@njit(inline="always", **_fast)
def _regimes_from_state(n, y, model, regime):
    for i in range(n):
        regime[i] = _regime_of(y[i], model[P_D1])
        regime[n + i] = _regime_of(y[2 * n + i], model[P_D2])


@njit(**_fast)
def _violation(x, r, d):
    """(new regime, boundary level) if `x` left regime `r`, else (r, 0)."""
    if r == 1:
        if x < d:
            return 0, d
    elif r == -1:
        if x > -d:
            return 0, -d
    else:
        if x > d:
            return 1, d
        if x < -d:
            return -1, -d
    return r, 0.0


@njit(**_fast)
def _record(n, y0, y1, h, regime, model, stats):
    """Accumulate regime times (all meshes) and the x_s1 range over an accepted substep."""
    literally(n)
    for m in range(2 * n):
        r = regime[m]
        col = DRIVE if r == 1 else (BACK if r == -1 else GAP)
        stats[m * 3 + col] += h
    # x_s1 extremes: step ends and the interior extremum of the Hermite interpolant
    x0, v0, x1, v1 = y0[0], y0[n], y1[0], y1[n]
    lo = 6 * n
    hi = 6 * n + 1
    for x in (x0, x1):
        if x < stats[lo]:
            stats[lo] = x
        if x > stats[hi]:
            stats[hi] = x
    if v0 * v1 < 0.0:
        a = 6.0 * (x0 - x1) + 3.0 * h * (v0 + v1)
        b = -6.0 * (x0 - x1) - 4.0 * h * v0 - 2.0 * h * v1
        cc = h * v0
        roots = np.empty(2)
        nr = 0
        if abs(a) < 1e-300:
            if b != 0.0:
                roots[0] = -cc / b
                nr = 1
        else:
            disc = b * b - 4 * a * cc
            if disc >= 0.0:
                sq = math.sqrt(disc)
                roots[0] = (-b + sq) / (2 * a)
                roots[1] = (-b - sq) / (2 * a)
                nr = 2
        for k in range(nr):
            th = roots[k]
            if 0.0 < th < 1.0:
                x = _hermite(x0, v0, x1, v1, h, th)
                if x < stats[lo]:
                    stats[lo] = x
                if x > stats[hi]:
                    stats[hi] = x


@njit(**_fast)
def _advance_step(n, y, regime, s, grid_tau0, grid_dtau, grid_piece, grid_wrap, table,
                  breaks, coeffs, offsets, model, T, locate, ws, cw, iws, recording, stats, dense, n_dense, t_base):
    """Advance `y` over grid step `s`; returns the number of dense samples written."""
    literally(n)
    nd = 4 * n
    k1, k2, k3, k4, tmp, ynew = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5]
    fs = ws[6]
    fr = ws[7]
    cross_th = ws[8]
    c0, cm, c1 = cw[0], cw[1], cw[2]
    cross_to = np.empty(2 * n, dtype=np.int64)
    tau_a = grid_tau0[s]
    tau_b = tau_a + grid_dtau[s]
    piece = grid_piece[s]
    wrap = grid_wrap[s]
    regular = True
    events = 0
    while True:
        h = (tau_b - tau_a) * T
        if regular:
            _rk4(n, y, h, table[s, 0], table[s, 1], table[s, 2], regime, model, k1, k2, k3, k4, tmp, fs, fr, ynew)
        else:
            coefficients_at(n, tau_a, piece, wrap, breaks, coeffs, offsets, model, c0)
            coefficients_at(n, 0.5 * (tau_a + tau_b), piece, wrap, breaks, coeffs, offsets, model, cm)
            coefficients_at(n, tau_b, piece, wrap, breaks, coeffs, offsets, model, c1)
            _rk4(n, y, h, c0, cm, c1, regime, model, k1, k2, k3, k4, tmp, fs, fr, ynew)
        if not locate:  # reference mode: regimes re-read from the state after each step
            if recording:
                _record(n, y, ynew, h, regime, model, stats)
            for q in range(nd):
                y[q] = ynew[q]
            _regimes_from_state(n, y, model, regime)
            break
        # earliest crossing among meshes that left their regime
        th_min = 2.0
        m_min = -1
        r_new = 0
        for m in range(2 * n):
            q = m if m < n else n + m
            d = model[P_D1] if m < n else model[P_D2]
            r2, level = _violation(ynew[q], regime[m], d)
            cross_th[m] = 2.0
            cross_to[m] = r2
            if r2 != regime[m]:
                th = _first_crossing(y[q], y[q + n], ynew[q], ynew[q + n], h, level)
                cross_th[m] = th
                if th < th_min:
                    th_min = th
                    m_min = m
                    r_new = r2
        if m_min < 0 or events >= MAX_EVENTS_PER_STEP:
            if recording:
                _record(n, y, ynew, h, regime, model, stats)
            for q in range(nd):
                y[q] = ynew[q]
            if m_min >= 0:  # event budget spent: resynchronise regimes with the state
                _regimes_from_state(n, y, model, regime)
            break
        events += 1
        regular = False
        if th_min * h > 1e-13 * T:
            if th_min < 1.0:
                tau_e = tau_a + th_min * (tau_b - tau_a)
                h_e = (tau_e - tau_a) * T
                coefficients_at(n, tau_a, piece, wrap, breaks, coeffs, offsets, model, c0)
                coefficients_at(n, 0.5 * (tau_a + tau_e), piece, wrap, breaks, coeffs, offsets, model, cm)
                coefficients_at(n, tau_e, piece, wrap, breaks, coeffs, offsets, model, c1)
                _rk4(n, y, h_e, c0, cm, c1, regime, model, k1, k2, k3, k4, tmp, fs, fr, ynew)
            else:
                tau_e = tau_b
                h_e = h
            if recording:
                _record(n, y, ynew, h_e, regime, model, stats)
            for q in range(nd):
                y[q] = ynew[q]
            tau_a = tau_e
        if recording and m_min == 0:
            if regime[0] == 1 or r_new == 1:
                stats[6 * n + 2] += 1.0  # crossing of Pi_s (x_s1 = D1)
            else:
                stats[6 * n + 3] += 1.0  # crossing of Pi_b (x_s1 = -D1)
        # Meshes crossing at the same instant switch together: in-phase planets with equal
        # states must stay bitwise symmetric (docs/model.md, neutral modes).
        for m in range(2 * n):
            if cross_th[m] <= th_min + 1e-12:
                regime[m] = cross_to[m]
        if dense.shape[0] > 0 and n_dense < dense.shape[0] and tau_a < tau_b:
            dense[n_dense, 0] = t_base + tau_a * T
            for q in range(nd):
                dense[n_dense, 1 + q] = y[q]
            n_dense += 1
        if tau_b - tau_a <= 1e-15:
            break
    if dense.shape[0] > 0 and n_dense < dense.shape[0]:
        dense[n_dense, 0] = t_base + tau_b * T
        for q in range(nd):
            dense[n_dense, 1 + q] = y[q]
        n_dense += 1
    return n_dense


@njit(**_fast)
def _advance_period(n, y, regime, grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs,
                    offsets, model, locate, ws, cw, iws, recording, stats, dense, n_dense, t_base):
    """One period. The common step (no mesh leaves its regime) is handled here without a
    call; a step with a crossing is redone by `_advance_step`, which locates the events."""
    literally(n)
    T = model[P_T]
    nd = 4 * n
    d1 = model[P_D1]
    d2 = model[P_D2]
    k1, k2, k3, k4, tmp, ynew = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5]
    fs = ws[6]
    fr = ws[7]
    want_dense = dense.shape[0] > 0
    for s in range(grid_tau0.shape[0]):
        if not locate:
            n_dense = _advance_step(n, y, regime, s, grid_tau0, grid_dtau, grid_piece, grid_wrap, table,
                                    breaks, coeffs, offsets, model, T, locate, ws, cw, iws, recording, stats,
                                    dense, n_dense, t_base)
            continue
        h = grid_dtau[s] * T
        _rk4(n, y, h, table[s, 0], table[s, 1], table[s, 2], regime, model, k1, k2, k3, k4, tmp, fs, fr, ynew)
        crossed = False
        for i in range(n):
            r, _ = _violation(ynew[i], regime[i], d1)
            r2, _ = _violation(ynew[2 * n + i], regime[n + i], d2)
            if r != regime[i] or r2 != regime[n + i]:
                crossed = True
        if crossed:
            n_dense = _advance_step(n, y, regime, s, grid_tau0, grid_dtau, grid_piece, grid_wrap, table,
                                    breaks, coeffs, offsets, model, T, locate, ws, cw, iws, recording, stats,
                                    dense, n_dense, t_base)
            continue
        if recording:
            _record(n, y, ynew, h, regime, model, stats)
        for q in range(nd):
            y[q] = ynew[q]
        if want_dense and n_dense < dense.shape[0]:
            dense[n_dense, 0] = t_base + (grid_tau0[s] + grid_dtau[s]) * T
            for q in range(nd):
                dense[n_dense, 1 + q] = y[q]
            n_dense += 1
    return n_dense


@njit(**_fast)
def _bounded(y, bound):
    for q in range(y.shape[0]):
        v = y[q]
        if not (abs(v) <= bound):  # also catches NaN
            return False
    return True


@njit(**_fast)
def _period_of(points, count, n_max, tol):
    """Smallest n <= n_max with |P[k+n] - P[k]| <= tol * scale for all k; 0 if none."""
    nd = points.shape[1]
    scale = 1.0
    for k in range(count):
        for q in range(nd):
            a = abs(points[k, q])
            if a > scale:
                scale = a
    lim = tol * scale
    for n in range(1, n_max + 1):
        if 2 * n > count:
            break
        ok = True
        for k in range(count - n):
            for q in range(nd):
                if abs(points[k + n, q] - points[k, q]) > lim:
                    ok = False
                    break
            if not ok:
                break
        if ok:
            return n
    return 0


@njit(**_fast)
def _project_on_constraint(n, d):
    """Orthogonal projection onto x_s,i + x_r,i = x_s,j + x_r,j (and velocities), renormalised."""
    for off in (0, n):
        mean = 0.0
        for i in range(n):
            mean += d[off + i] + d[2 * n + off + i]
        mean /= n
        for i in range(n):
            excess = 0.5 * (d[off + i] + d[2 * n + off + i] - mean)
            d[off + i] -= excess
            d[2 * n + off + i] -= excess
    norm = 0.0
    for q in range(4 * n):
        norm += d[q] * d[q]
    norm = math.sqrt(norm)
    if norm > 0.0:
        for q in range(4 * n):
            d[q] /= norm


@njit(**_fast)
def _constrained_direction(n, out):
    """A fixed unit perturbation that respects x_s,i + x_r,i = x_s,j + x_r,j (and for the
    velocities), so the Lyapunov estimate never sees the neutral modes."""
    norm = 0.0
    for i in range(n):
        a = 0.37 + 0.11 * i
        b = -0.23 + 0.07 * i
        out[i] = a
        out[2 * n + i] = 0.5 - a
        out[n + i] = b
        out[3 * n + i] = -0.2 - b
    for q in range(4 * n):
        norm += out[q] * out[q]
    norm = math.sqrt(norm)
    for q in range(4 * n):
        out[q] /= norm


@njit(**_fast)
def integrate_cell(n, y0, n_transient, n_record, early_stop, es_tol, es_min, period_tol, n_max, chaos_tol,
                   lyap_d0, grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs, offsets,
                   model, locate, poincare, stats, dense):
    """One cell. Fills poincare (n_record, 4N), stats; returns (period, motion, lyapunov,
    transient periods run, dense samples written)."""
    literally(n)
    nd = 4 * n
    T = model[P_T]
    bound = model[P_BOUND]
    ws = np.empty((9, nd))  # state-sized work rows; 2N <= 4N fits fs, fr, cross_th
    cw = np.empty((3, 7 * n + 1))  # coefficient vectors at the three RK4 stage times
    iws = np.empty(2 * n, dtype=np.int64)
    y = y0.copy()
    regime = np.empty(2 * n, dtype=np.int64)
    _regimes_from_state(n, y, model, regime)
    dummy = np.zeros(6 * n + 4)
    hist_len = 2 * n_max + 2
    hist = np.empty((hist_len, nd))
    ordered = np.empty((hist_len, nd))
    n_dense = 0
    transient_end = n_transient
    k = 0
    while k < transient_end:
        _advance_period(n, y, regime, grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs,
                        offsets, model, locate, ws, cw, iws, False, dummy, dense[:0], 0, 0.0)
        k += 1
        if not _bounded(y, bound):
            poincare[:, :] = np.nan
            return 0, M_UNBOUNDED, np.nan, k, n_dense
        if early_stop and transient_end == n_transient:
            for q in range(nd):
                hist[k % hist_len, q] = y[q]
            if k >= es_min:
                count = min(k, hist_len)
                for j in range(count):
                    src = (k - count + 1 + j) % hist_len
                    for q in range(nd):
                        ordered[j, q] = hist[src, q]
                per = _period_of(ordered[:count], count, n_max, es_tol)
                if per > 0:
                    # keep the recorded window in the same phase of the orbit as a full run
                    transient_end = k + ((n_transient - k) % per)
    # recording window, with a partner trajectory for the Lyapunov exponent
    for q in range(6 * n):
        stats[q] = 0.0
    stats[6 * n] = np.inf
    stats[6 * n + 1] = -np.inf
    stats[6 * n + 2] = 0.0
    stats[6 * n + 3] = 0.0
    direction = np.empty(nd)
    _constrained_direction(n, direction)
    yp = np.empty(nd)
    for q in range(nd):
        yp[q] = y[q] + lyap_d0 * direction[q]
    regime_p = np.empty(2 * n, dtype=np.int64)
    _regimes_from_state(n, yp, model, regime_p)
    log_sum = 0.0
    for j in range(n_record):
        n_dense = _advance_period(n, y, regime, grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs,
                                  offsets, model, locate, ws, cw, iws, True, stats, dense, n_dense, (k + j) * T)
        _advance_period(n, yp, regime_p, grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs,
                        offsets, model, locate, ws, cw, iws, False, dummy, dense[:0], 0, 0.0)
        if not _bounded(y, bound):
            for jj in range(j, n_record):
                for q in range(nd):
                    poincare[jj, q] = np.nan
            return 0, M_UNBOUNDED, np.nan, k, n_dense
        for q in range(nd):
            poincare[j, q] = y[q]
        dist = 0.0
        for q in range(nd):
            dq = yp[q] - y[q]
            dist += dq * dq
        dist = math.sqrt(dist)
        if dist > 0.0 and math.isfinite(dist):
            log_sum += math.log(dist / lyap_d0)
            for q in range(nd):
                direction[q] = (yp[q] - y[q]) / dist
            # Round-off leaks into the neutral modes (planet differences of x_s + x_r) and
            # renormalisation would amplify that leak every period: project it out.
            _project_on_constraint(n, direction)
            for q in range(nd):
                yp[q] = y[q] + lyap_d0 * direction[q]
        else:
            _constrained_direction(n, direction)
            for q in range(nd):
                yp[q] = y[q] + lyap_d0 * direction[q]
        _regimes_from_state(n, yp, model, regime_p)
    lyap = log_sum / (n_record * T)
    per = _period_of(poincare, n_record, n_max, period_tol)
    if per > 0:
        motion = M_PERIODIC
    elif lyap * T > chaos_tol:
        motion = M_CHAOTIC
    else:
        motion = M_QUASIPERIODIC
    return per, motion, lyap, k, n_dense


@njit(**_fast)
def _cell_into(n, c, y0, n_transient, n_record, early_stop, es_tol, es_min, period_tol, n_max, chaos_tol,
               lyap_d0, grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs, offsets,
               model, locate, poincare, stats, period, motion, lyapunov, transient):
    literally(n)
    empty = np.empty((0, 4 * n + 1))
    per, mot, lyap, k, _ = integrate_cell(
        n, y0[c], n_transient, n_record, early_stop, es_tol, es_min, period_tol, n_max, chaos_tol, lyap_d0,
        grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs, offsets, model, locate,
        poincare[c], stats[c], empty,
    )
    period[c] = per
    motion[c] = mot
    lyapunov[c] = lyap
    transient[c] = k


@njit(parallel=True, nogil=True, cache=True, error_model="numpy")
def integrate_batch(n, y0, n_transient, n_record, early_stop, es_tol, es_min, period_tol, n_max, chaos_tol,
                    lyap_d0, grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs, offsets,
                    model, locate, poincare, stats, period, motion, lyapunov, transient):
    """Cells in parallel on Numba's threads."""
    literally(n)
    for c in prange(y0.shape[0]):
        _cell_into(n, c, y0, n_transient, n_record, early_stop, es_tol, es_min, period_tol, n_max, chaos_tol,
                   lyap_d0, grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs, offsets,
                   model, locate, poincare, stats, period, motion, lyapunov, transient)


@njit(nogil=True, cache=True, error_model="numpy")
def integrate_batch_serial(n, y0, n_transient, n_record, early_stop, es_tol, es_min, period_tol, n_max,
                           chaos_tol, lyap_d0, grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks,
                           coeffs, offsets, model, locate, poincare, stats, period, motion, lyapunov, transient):
    """Cells one after another on the calling thread: safe from any number of threads
    (Dask worker threads), where Numba's workqueue layer must not be entered concurrently."""
    literally(n)
    for c in range(y0.shape[0]):
        _cell_into(n, c, y0, n_transient, n_record, early_stop, es_tol, es_min, period_tol, n_max, chaos_tol,
                   lyap_d0, grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs, offsets,
                   model, locate, poincare, stats, period, motion, lyapunov, transient)


@njit(nogil=True, cache=True, error_model="numpy")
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
