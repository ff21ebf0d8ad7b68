"""Numba kernels: RK4 on a switching-aligned grid with event location at x = +-D, the
variational equations with saltation matrices, periodic orbits by shooting, and the
evidence-based classification of one cell.

State layout (4N): [x_s1..x_sN, v_s1..v_sN, x_r1..x_rN, v_r1..v_rN]. Mesh m = 0..N-1 are
the sun-planet meshes (coordinate x_s,m), m = N..2N-1 the planet-ring meshes. A mesh's
contact regime is +1 drive side, 0 separated, -1 back side; it is held fixed over a step
and switched only at a located crossing, so the right-hand side is smooth inside a step.

Inside a regime the right-hand side is affine in the state, f = A(t, regime) y + b(t): the
tangent dynamics A v is `_rhs` evaluated with a model vector whose constant terms (loads,
excitation, backlash offsets) are zero (`model_lin`). RK4 applied to the tangents with the
same stages is then exactly the derivative of the RK4 step, and at a state-triggered
switch the tangents are multiplied by the saltation matrix.

Time-dependent coefficients, vector c (7N + 1):
  c[0:N] k_s,i  c[N:2N] k_r,i  c[2N:3N] h_s,i  c[3N:4N] h_ps,i  c[4N:5N] h_2s,i
  c[5N:6N] h_r,i  c[6N:7N] h_pr,i  c[7N] cos(w t)
"""

from __future__ import annotations

import math

import numpy as np
from numba import literally, njit, prange

from .vocabulary import Motion, Reason

# model scalar vector indices
P_N, P_OS, P_OP, P_OC, P_F1, P_F2, P_A1, P_A2, P_D1, P_D2, P_ZS, P_ZR, P_T, P_MUS, P_MUR, P_BOUND = range(16)
N_MODEL = 16

# regime-time columns
DRIVE, GAP, BACK = 0, 1, 2

# motion codes and why a cell is undetermined: plain ints (Numba freezes them as constants)
# taken from the one vocabulary (pgtcore/vocabulary.py)
M_UNDETERMINED, M_PERIODIC, M_QUASIPERIODIC, M_CHAOTIC, M_UNBOUNDED = (
    int(Motion.UNDETERMINED), int(Motion.PERIODIC), int(Motion.QUASIPERIODIC), int(Motion.CHAOTIC),
    int(Motion.UNBOUNDED))
R_NONE, R_CONTRACTING, R_INCONCLUSIVE, R_UNSTABLE_ONLY, R_EARLY, R_TRANSIENT = (
    int(Reason.NONE), int(Reason.CONTRACTING), int(Reason.INCONCLUSIVE), int(Reason.UNSTABLE_ONLY),
    int(Reason.EARLY), int(Reason.TRANSIENT))

MAX_EVENTS_PER_STEP = 64
MAX_SECTIONS = 32  # Pi_s / Pi_b crossings kept per cell

# integer settings
(I_METHOD, I_N_MIN, I_BUDGET, I_N_RECORD, I_CHECK_EVERY, I_N_MAX, I_NEWTON_ITERS,
 I_PROBE_START, I_PROBE_EVERY, I_LOCATE, I_EARLY_STOP, I_ES_MIN) = range(12)
N_ICFG = 12
METHOD_FIXED, METHOD_SHOOTING = 0, 1
# float settings
F_PERIOD_TOL, F_SHOOT_TOL, F_NEWTON_TOL, F_CAPTURE, F_CHAOS_TOL, F_ES_TOL, F_GRAZE_TOL, F_VERIFY_FACTOR = range(8)
N_FCFG = 8
# per-cell results
(O_PERIOD, O_MOTION, O_LYAP, O_LYAP_ERR, O_RESIDUAL, O_DISTANCE, O_TRANSIENT, O_RECORD, O_REASON,
 O_WORK, O_RHO, O_CAPTURED) = range(12)
N_INFO = 12
# Newton status
S_CONVERGED, S_NOT_CONVERGED, S_DIVERGED = 0, 1, 2


def n_stats(n: int) -> int:
    """Length of a cell's statistics vector: regime times (2N meshes x 3), x_s1 min/max,
    Pi_s/Pi_b crossing counts, grazing distance, section entries written."""
    return 6 * n + 6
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
    """Accumulate regime times (all meshes), the x_s1 range and the grazing distance (the
    closest interior extremum of x_s1 to +-D1) over an accepted substep."""
    literally(n)
    for m in range(2 * n):
        r = regime[m]
        col = DRIVE if r == 1 else (BACK if r == -1 else GAP)
        stats[m * 3 + col] += h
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
        r0 = -1.0
        r1 = -1.0
        if abs(a) < 1e-300:
            if b != 0.0:
                r0 = -cc / b
        else:
            disc = b * b - 4 * a * cc
            if disc >= 0.0:
                sq = math.sqrt(disc)
                r0 = (-b + sq) / (2 * a)
                r1 = (-b - sq) / (2 * a)
        d1 = model[P_D1]
        for th in (r0, r1):
            if 0.0 < th < 1.0:
                x = _hermite(x0, v0, x1, v1, h, th)
                if x < stats[lo]:
                    stats[lo] = x
                if x > stats[hi]:
                    stats[hi] = x
                g = min(abs(x - d1), abs(x + d1))
                if g < stats[6 * n + 4]:
                    stats[6 * n + 4] = g


@njit(**_fast)
def _tangent_step(n, tan, tan_out, h, c0, cm, c1, regime, model_lin, ws):
    """RK4 of the tangent rows with the stages of the state's step (exact derivative of
    the step: the right-hand side is affine in the state within a regime)."""
    for j in range(tan.shape[0]):
        _rk4(n, tan[j], h, c0, cm, c1, regime, model_lin, ws[0], ws[1], ws[2], ws[3], ws[4], ws[6], ws[7], tan_out[j])


@njit(**_fast)
def _saltation(n, y, c, regime, m, r_new, model, tan, ws):
    """Tangents across the switch of mesh m (h(y) = x_m -+ D = 0) to regime r_new:
    v <- v + (f+ - f-) (e_q . v) / (e_q . f-), e_q . f- = x_m' at the crossing. The jumps of
    simultaneous switches add (each mesh force depends on its own regime only), so they
    may be applied one after another in any order."""
    if tan.shape[0] == 0:
        return
    nd = 4 * n
    q = m if m < n else n + m
    vel = y[q + n]
    if vel == 0.0:
        return
    fa = ws[9]
    fb = ws[10]
    _rhs(n, y, c, regime, model, ws[6], ws[7], fa)
    old = regime[m]
    regime[m] = r_new
    _rhs(n, y, c, regime, model, ws[6], ws[7], fb)
    regime[m] = old
    for j in range(tan.shape[0]):
        w = tan[j, q] / vel
        if w != 0.0:
            for i in range(nd):
                tan[j, i] += (fb[i] - fa[i]) * w


@njit(**_fast)
def _advance_step(n, y, regime, s, g, model, model_lin, T, locate, ws, cw, tan, tan_new, recording, stats, sec,
                  period_index, dense, n_dense, t_base):
    """Advance `y` (and the tangent rows `tan`) over grid step `s`, locating every contact
    switch; returns the number of dense samples written."""
    literally(n)
    grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs, offsets = g
    nd = 4 * n
    ynew = ws[5]
    cross_th = ws[8]
    c0, cm, c1 = cw[0], cw[1], cw[2]
    cross_to = np.empty(2 * n, dtype=np.int64)
    tau_a = grid_tau0[s]
    tau_b = tau_a + grid_dtau[s]
    piece = grid_piece[s]
    wrap = grid_wrap[s]
    regular = True
    events = 0
    n_tan = tan.shape[0]
    while True:
        h = (tau_b - tau_a) * T
        if regular:
            ca, cmid, cb = table[s, 0], table[s, 1], table[s, 2]
        else:
            coefficients_at(n, tau_a, piece, wrap, breaks, coeffs, offsets, model, c0)
            coefficients_at(n, 0.5 * (tau_a + tau_b), piece, wrap, breaks, coeffs, offsets, model, cm)
            coefficients_at(n, tau_b, piece, wrap, breaks, coeffs, offsets, model, c1)
            ca, cmid, cb = c0, cm, c1
        _rk4(n, y, h, ca, cmid, cb, regime, model, ws[0], ws[1], ws[2], ws[3], ws[4], ws[6], ws[7], ynew)
        if not locate:  # reference mode: regimes re-read from the state after each step
            if recording:
                _record(n, y, ynew, h, regime, model, stats)
            if n_tan > 0:
                _tangent_step(n, tan, tan_new, h, ca, cmid, cb, regime, model_lin, ws)
                tan[:, :] = tan_new
            for q in range(nd):
                y[q] = ynew[q]
            _regimes_from_state(n, y, model, regime)
            break
        th_min = 2.0
        m_min = -1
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
        if m_min < 0 or events >= MAX_EVENTS_PER_STEP:
            if recording:
                _record(n, y, ynew, h, regime, model, stats)
            if n_tan > 0:
                _tangent_step(n, tan, tan_new, h, ca, cmid, cb, regime, model_lin, ws)
                tan[:, :] = tan_new
            for q in range(nd):
                y[q] = ynew[q]
            if m_min >= 0:  # event budget spent (chattering): resynchronise regimes
                _regimes_from_state(n, y, model, regime)
            break
        events += 1
        regular = False
        moved = th_min * h > 1e-13 * T
        if moved:
            if th_min < 1.0:
                tau_e = tau_a + th_min * (tau_b - tau_a)
                h_e = (tau_e - tau_a) * T
                coefficients_at(n, tau_a, piece, wrap, breaks, coeffs, offsets, model, c0)
                coefficients_at(n, 0.5 * (tau_a + tau_e), piece, wrap, breaks, coeffs, offsets, model, cm)
                coefficients_at(n, tau_e, piece, wrap, breaks, coeffs, offsets, model, c1)
                _rk4(n, y, h_e, c0, cm, c1, regime, model, ws[0], ws[1], ws[2], ws[3], ws[4], ws[6], ws[7], ynew)
                ca, cmid, cend = c0, cm, c1
            else:
                tau_e = tau_b
                h_e = h
                cend = cb
            if recording:
                _record(n, y, ynew, h_e, regime, model, stats)
            if n_tan > 0:
                _tangent_step(n, tan, tan_new, h_e, ca, cmid, cend, regime, model_lin, ws)
                tan[:, :] = tan_new
            for q in range(nd):
                y[q] = ynew[q]
            tau_a = tau_e
        else:
            coefficients_at(n, tau_a, piece, wrap, breaks, coeffs, offsets, model, c0)
            cend = c0
        if recording and cross_th[0] <= th_min + 1e-12:
            pi_s = regime[0] == 1 or cross_to[0] == 1
            stats[6 * n + (2 if pi_s else 3)] += 1.0
            w = int(stats[6 * n + 5])
            if w < sec.shape[0]:
                sec[w, 0] = 1.0 if pi_s else -1.0
                sec[w, 1] = period_index
                sec[w, 2] = tau_a
                sec[w, 3] = y[n]
            stats[6 * n + 5] += 1.0
        # Meshes crossing at the same instant switch together: in-phase planets with equal
        # states must stay bitwise symmetric (docs/model.md, neutral modes).
        for m in range(2 * n):
            if cross_th[m] <= th_min + 1e-12:
                _saltation(n, y, cend, regime, m, cross_to[m], model, tan, ws)
        for m in range(2 * n):
            if cross_th[m] <= th_min + 1e-12:
                regime[m] = cross_to[m]
        if moved and dense.shape[0] > 0 and n_dense < dense.shape[0] and tau_a < tau_b:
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
def _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, tan, tan_new, recording, stats, sec,
                    period_index, dense, n_dense, t_base):
    """One period. The common step (no mesh leaves its regime) is handled here without a
    call; a step with a crossing is redone by `_advance_step`, which locates the events."""
    literally(n)
    grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs, offsets = g
    T = model[P_T]
    nd = 4 * n
    d1 = model[P_D1]
    d2 = model[P_D2]
    ynew = ws[5]
    n_tan = tan.shape[0]
    want_dense = dense.shape[0] > 0
    for s in range(grid_tau0.shape[0]):
        if not locate:
            n_dense = _advance_step(n, y, regime, s, g, model, model_lin, T, locate, ws, cw, tan, tan_new, recording,
                                    stats, sec, period_index, dense, n_dense, t_base)
            continue
        h = grid_dtau[s] * T
        _rk4(n, y, h, table[s, 0], table[s, 1], table[s, 2], regime, model, ws[0], ws[1], ws[2], ws[3], ws[4],
             ws[6], ws[7], ynew)
        crossed = False
        for i in range(n):
            r, _ = _violation(ynew[i], regime[i], d1)
            r2, _ = _violation(ynew[2 * n + i], regime[n + i], d2)
            if r != regime[i] or r2 != regime[n + i]:
                crossed = True
        if crossed:
            n_dense = _advance_step(n, y, regime, s, g, model, model_lin, T, locate, ws, cw, tan, tan_new, recording,
                                    stats, sec, period_index, dense, n_dense, t_base)
            continue
        if recording:
            _record(n, y, ynew, h, regime, model, stats)
        if n_tan > 0:
            _tangent_step(n, tan, tan_new, h, table[s, 0], table[s, 1], table[s, 2], regime, model_lin, ws)
            tan[:, :] = tan_new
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
def _scale_of(y):
    s = 1.0
    for q in range(y.shape[0]):
        a = abs(y[q])
        if a > s:
            s = a
    return s


@njit(**_fast)
def _distance(a, b):
    d = 0.0
    for q in range(a.shape[0]):
        e = abs(a[q] - b[q])
        if e > d:
            d = e
    return d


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
def _recent_period(hist, k, n_max, tol):
    """Loose candidate: smallest n whose last n + 1 repeats |P[j] - P[j-n]| (j = k-n..k)
    are all within tol * scale; the history ring holds 2 n_max + 2 points ending at k."""
    length = hist.shape[0]
    nd = hist.shape[1]
    for n in range(1, n_max + 1):
        if k < 2 * n + 1 or 2 * n + 1 > length:
            break
        scale = _scale_of(hist[k % length])
        ok = True
        for j in range(k - n, k + 1):
            a = hist[j % length]
            b = hist[(j - n) % length]
            for q in range(nd):
                if abs(a[q] - b[q]) > tol * scale:
                    ok = False
                    break
            if not ok:
                break
        if ok:
            return n
    return 0


@njit(**_fast)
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


@njit(**_fast)
def _constrained_direction(n, out):
    """A fixed unit tangent that respects x_s,i + x_r,i = x_s,j + x_r,j (and for the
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
def _periods(n, y, regime, count, g, model, model_lin, locate, ws, cw, tan, tan_new, bound):
    """`count` plain periods (no recording); False if the state left the bound."""
    empty_sec = np.empty((0, 4))
    empty_dense = np.empty((0, 4 * n + 1))
    dummy = np.zeros(6 * n + 6)
    for j in range(count):
        _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, tan, tan_new, False, dummy, empty_sec,
                        j, empty_dense, 0, 0.0)
        if not _bounded(y, bound):
            return False
    return True


@njit(**_fast)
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


@njit(**_fast)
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
    ws = np.empty((11, nd))
    cw = np.empty((3, 7 * n + 1))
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


@njit(**_fast)
def monodromy(n, x0, p, g, model, model_lin, locate, bound, out):
    """Full 4N x 4N monodromy of p periods from x0 (rows of `out`: M e_j), for tests."""
    literally(n)
    nd = 4 * n
    ws = np.empty((11, nd))
    cw = np.empty((3, 7 * n + 1))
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


@njit(**_fast)
def _reset_stats(n, stats):
    """Empty statistics: no time in any regime, an empty x_s1 range, no crossings."""
    for q in range(6 * n):
        stats[q] = 0.0
    stats[6 * n] = np.inf
    stats[6 * n + 1] = -np.inf
    stats[6 * n + 2] = 0.0
    stats[6 * n + 3] = 0.0
    stats[6 * n + 4] = np.inf
    stats[6 * n + 5] = 0.0


@njit(**_fast)
def _window(n, y, regime, count, g, model, model_lin, locate, ws, cw, tan1, tan1_new, stats, sec, poincare, logs,
            period0, bound, basis):
    """A recorded window of `count` periods: Poincare points, regime statistics, sections,
    and the tangent's logarithmic growth per period (a Lyapunov record). Returns False if
    the state left the bound."""
    nd = 4 * n
    _reset_stats(n, stats)
    direction = tan1[0]
    _constrained_direction(n, direction)
    _project_on_basis(basis, direction)
    empty_dense = np.empty((0, nd + 1))
    for j in range(count):
        _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, tan1, tan1_new, True, stats, sec,
                        period0 + j, empty_dense, 0, 0.0)
        if not _bounded(y, bound):
            return False
        for q in range(nd):
            poincare[j, q] = y[q]
        norm = 0.0
        for q in range(nd):
            norm += direction[q] * direction[q]
        norm = math.sqrt(norm)
        if norm > 0.0 and math.isfinite(norm):
            logs[j] = math.log(norm)
            # round-off leaks into the neutral modes, renormalisation would amplify it
            _project_on_basis(basis, direction)
        else:
            logs[j] = 0.0
            _constrained_direction(n, direction)
            _project_on_basis(basis, direction)
    return True


@njit(**_fast)
def _lyapunov_of(logs, count, T):
    """Exponent per unit time over the record and its standard error from 8 blocks."""
    total = 0.0
    for j in range(count):
        total += logs[j]
    lam = total / (count * T)
    blocks = 8 if count >= 16 else 0
    if blocks == 0:
        return lam, np.inf
    size = count // blocks
    mean = 0.0
    vals = np.empty(blocks)
    for b in range(blocks):
        acc = 0.0
        for j in range(b * size, (b + 1) * size):
            acc += logs[j]
        vals[b] = acc / (size * T)
        mean += vals[b]
    mean /= blocks
    var = 0.0
    for b in range(blocks):
        var += (vals[b] - mean) ** 2
    var /= blocks - 1
    return lam, math.sqrt(var / blocks)


@njit(**_fast)
def invariant_curve(x, v, count):
    """Positive evidence of a quasi-periodic response: the Poincare points (x, v) lie on q
    closed curves (q = 1..4, visited in turn) around which the map acts as an
    order-preserving circle map (at most one cyclic descent of the image angles, the
    signature of a rotation), with a radius that neither shrinks nor grows over the record
    (a slowly contracting focus also rotates in order). Returns q, or 0 if no evidence."""
    for q in range(1, 5):
        per = count // q
        if per < 16:
            break
        ok = True
        for r in range(q):
            xs = np.empty(per)
            vs = np.empty(per)
            for i in range(per):
                xs[i] = x[r + q * i]
                vs[i] = v[r + q * i]
            cx = xs.mean()
            cv = vs.mean()
            ang = np.empty(per)
            rad = np.empty(per)
            for i in range(per):
                ang[i] = math.atan2(vs[i] - cv, xs[i] - cx)
                rad[i] = math.hypot(vs[i] - cv, xs[i] - cx)
            if rad.mean() <= 1e-9 * max(1.0, abs(cx) + abs(cv)):
                ok = False
                break
            half = per // 2
            first = rad[:half].mean()
            second = rad[half:].mean()
            if abs(second - first) > 0.05 * max(first, second):
                ok = False
                break
            order = np.argsort(ang[: per - 1])
            descents = 0
            for i in range(per - 1):
                a = ang[order[i] + 1]
                b = ang[order[(i + 1) % (per - 1)] + 1]
                if b < a:
                    descents += 1
            if descents > 1:
                ok = False
                break
        if ok:
            return q
    return 0


@njit(**_fast)
def _classify_window(n, poincare, count, logs, T, chaos_tol, info):
    """Chaotic / quasi-periodic by evidence over a recorded window; 0 (undetermined) with
    the reason otherwise. Returns the motion code."""
    lam, err = _lyapunov_of(logs, count, T)
    info[O_LYAP] = lam
    info[O_LYAP_ERR] = err
    if lam * T > chaos_tol and lam > 3.0 * err:
        return M_CHAOTIC
    if abs(lam * T) <= chaos_tol or abs(lam) <= 3.0 * err:
        if invariant_curve(poincare[:count, 0], poincare[:count, n], count) > 0:
            return M_QUASIPERIODIC
    info[O_REASON] = R_CONTRACTING if lam * T < -chaos_tol else R_INCONCLUSIVE
    return M_UNDETERMINED


@njit(**_fast)
def _orbit_record(n, x_star, p, g, model, model_lin, locate, ws, cw, stats, sec, poincare, final, bound):
    """Rates, sections and Poincare points over exactly one cycle (p periods) of a
    converged orbit; the record repeats the cycle."""
    nd = 4 * n
    y = x_star.copy()
    regime = np.empty(2 * n, dtype=np.int64)
    _regimes_from_state(n, y, model, regime)
    tan = np.empty((0, nd))
    _reset_stats(n, stats)
    cycle = np.empty((p, nd))
    empty_dense = np.empty((0, nd + 1))
    for j in range(p):
        for q in range(nd):
            cycle[j, q] = y[q]
        _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, tan, tan, True, stats, sec, j,
                        empty_dense, 0, 0.0)
        if not _bounded(y, bound):
            return False
    for j in range(poincare.shape[0]):
        for q in range(nd):
            poincare[j, q] = cycle[(j + 1) % p, q]  # record point j is the state after period j
    for q in range(nd):
        final[q] = cycle[poincare.shape[0] % p, q]
    return True


@njit(**_fast)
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
        if not _periods(n, y, regime, 1, g, model, model_lin, locate, ws, cw, tan, tan, bound):
            return p
        if p % q == 0 and _distance(y, x_star) <= 1e-8 * scale:
            return q
    return p


@njit(**_fast)
def _matches_cycle(x, pts, p, tol):
    """Index of the cycle point within tol * scale of x, or -1."""
    scale = _scale_of(x)
    for j in range(p):
        if _distance(x, pts[j]) <= tol * scale:
            return j
    return -1


@njit(**_fast)
def _transient_period(n, y, regime, g, model, model_lin, locate, ws, cw, hist, k, bound):
    """Period k of the transient (no recording); its Poincare point goes into the ring
    history. False if the state left the bound."""
    nd = 4 * n
    no_tan = np.empty((0, nd))
    _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, no_tan, no_tan, False, np.empty(0),
                    np.empty((0, 4)), k, np.empty((0, nd + 1)), 0, 0.0)
    if not _bounded(y, bound):
        return False
    hist[k % hist.shape[0]] = y
    return True


@njit(**_fast)
def _mark_unbounded(poincare, final, info, k, work):
    poincare[:, :] = np.nan
    final[:] = np.nan
    info[O_PERIOD] = 0
    info[O_MOTION] = M_UNBOUNDED
    info[O_TRANSIENT] = k
    info[O_WORK] = work


@njit(**_fast)
def integrate_cell(n, y0, icfg, fcfg, basis, g, model, model_lin, known_pts, known_p, known_n,
                   poincare, stats, sec, mult, final, info):
    """One cell: adaptive transient, periodic orbit by shooting when the Poincare sequence
    suggests a period, otherwise a recorded window classified by evidence.

    Fills poincare (n_record, 4N), stats, sec (sections), mult (d, 2), final (4N) and
    info (N_INFO: period, motion, lyapunov, its error, Newton residual, distance of the
    cell from its orbit when assigned, transient periods, record periods, reason, work in
    period-equivalents, spectral radius, 1 if captured by a known orbit)."""
    literally(n)
    nd = 4 * n
    d = basis.shape[0]
    T = model[P_T]
    bound = model[P_BOUND]
    locate = icfg[I_LOCATE] != 0
    n_record = icfg[I_N_RECORD]
    n_max = icfg[I_N_MAX]
    ws = np.empty((11, nd))
    cw = np.empty((3, 7 * n + 1))
    no_tan = np.empty((0, nd))
    tan1 = np.empty((1, nd))
    tan1_new = np.empty((1, nd))
    logs = np.empty(n_record)
    for i in range(info.shape[0]):
        info[i] = 0.0
    info[O_LYAP] = np.nan
    info[O_LYAP_ERR] = np.nan
    info[O_RESIDUAL] = np.nan
    info[O_DISTANCE] = np.nan
    info[O_RHO] = np.nan
    for i in range(d):
        mult[i, 0] = np.nan
        mult[i, 1] = np.nan
    y = y0.copy()
    regime = np.empty(2 * n, dtype=np.int64)
    _regimes_from_state(n, y, model, regime)
    hist_len = 2 * n_max + 2
    hist = np.empty((hist_len, nd))
    work = 0.0
    k = 0
    if icfg[I_METHOD] == METHOD_FIXED:
        # brute force: a fixed transient (optionally ended by a strict repeat), one record
        n_tr = icfg[I_N_MIN]
        transient_end = n_tr
        while k < transient_end:
            k += 1
            work += 1.0
            if not _transient_period(n, y, regime, g, model, model_lin, locate, ws, cw, hist, k, bound):
                _mark_unbounded(poincare, final, info, k, work)
                return
            if icfg[I_EARLY_STOP] != 0 and transient_end == n_tr and k >= icfg[I_ES_MIN]:
                per = _recent_period(hist, k, n_max, fcfg[F_ES_TOL])
                if per > 0:
                    transient_end = k + ((n_tr - k) % per)
        if not _window(n, y, regime, n_record, g, model, model_lin, locate, ws, cw, tan1, tan1_new, stats, sec,
                       poincare, logs, 0, bound, basis):
            _mark_unbounded(poincare, final, info, k, work + 2.0 * n_record)
            return
        work += 2.0 * n_record
        per = _period_of(poincare, n_record, min(n_max, n_record // 2), fcfg[F_PERIOD_TOL])
        if per > 0:
            motion = M_PERIODIC
            lam, err = _lyapunov_of(logs, n_record, T)
            info[O_LYAP] = lam
            info[O_LYAP_ERR] = err
        else:
            motion = _classify_window(n, poincare, n_record, logs, T, fcfg[F_CHAOS_TOL], info)
        info[O_PERIOD] = per
        info[O_MOTION] = motion
        info[O_TRANSIENT] = k
        info[O_RECORD] = n_record
        info[O_WORK] = work
        for q in range(nd):
            final[q] = y[q]
        return

    # shooting method
    budget = icfg[I_BUDGET]
    check_every = max(1, icfg[I_CHECK_EVERY])
    next_check = icfg[I_N_MIN]
    next_probe = icfg[I_PROBE_START]
    loose = fcfg[F_SHOOT_TOL]
    x_star = np.empty(nd)
    x_try = np.empty(nd)
    mult_try = np.empty((d, 2))
    found_unstable = False
    # checks at which the cell sat on a converged unstable orbit (within early_stop_tol):
    # two, at least check_every periods apart, and the cell lives on an invariant set where
    # the orbit's instability never acts (Sect. 4.2's planet-symmetric orbits, unstable only
    # to asymmetric perturbations that stay exactly zero): more periods change nothing
    on_unstable = 0
    resolved = False
    period = 0
    motion = M_UNDETERMINED
    while k < budget:
        k += 1
        work += 1.0
        if not _transient_period(n, y, regime, g, model, model_lin, locate, ws, cw, hist, k, bound):
            _mark_unbounded(poincare, final, info, k, work)
            return
        candidate = 0
        captured = False
        if k >= next_check:
            next_check = k + check_every
            candidate = _recent_period(hist, k, n_max, loose)
            if candidate == 0:
                scale = _scale_of(y)
                for a in range(known_n[0]):
                    pa = known_p[a]
                    for j in range(pa):
                        if _distance(y, known_pts[a, j]) <= fcfg[F_CAPTURE] * scale:
                            candidate = pa
                            captured = True
                            break
                    if captured:
                        break
        if candidate > 0:
            span = candidate
            sat_on_unstable = False
            q = 0
            while q < candidate and not resolved:
                q += 1
                if candidate % q != 0:
                    continue
                status, res, iters = shoot(n, y, q, g, model, model_lin, basis, locate, icfg[I_NEWTON_ITERS],
                                           fcfg[F_NEWTON_TOL], bound, x_try, mult_try)
                work += (iters + 1) * q * (1.0 + d)
                if status != S_CONVERGED:
                    continue
                rho = math.hypot(mult_try[0, 0], mult_try[0, 1])
                if rho >= 1.0:
                    found_unstable = True
                    if _distance(y, x_try) <= fcfg[F_ES_TOL] * _scale_of(x_try):
                        sat_on_unstable = True
                    # a multiplier through -1: the attractor nearby may have twice the period
                    if (mult_try[0, 1] == 0.0 and mult_try[0, 0] < -1.0 and q == candidate
                            and 2 * candidate <= n_max):
                        candidate = 2 * candidate
                        span = candidate
                    continue
                # The cell must be seen converging to the orbit: its distance must fall by
                # verify_factor (in spans of the loose repeat, so a spiral's rotation does not
                # mask the approach) within a few times the contraction time the multipliers
                # predict. Near a stable orbit with a small basin a trajectory can pass close
                # by and leave (Sect. 4.2's sieve-like basins): passing close is no evidence.
                length = max(span, q)
                d_first = _distance(y, x_try) / _scale_of(x_try)
                rate = -math.log(max(rho, 1e-300)) / q  # contraction per period
                cap = 4.0 * math.log(1.0 / fcfg[F_VERIFY_FACTOR]) / max(rate, 1e-12) + 2 * length
                spent = 0
                approaching = False
                while True:
                    if not _periods(n, y, regime, length, g, model, model_lin, locate, ws, cw, no_tan, no_tan, bound):
                        _mark_unbounded(poincare, final, info, k, work)
                        return
                    k += length
                    work += length
                    spent += length
                    d_now = _distance(y, x_try) / _scale_of(x_try)
                    if d_now <= fcfg[F_VERIFY_FACTOR] * d_first or d_now <= 1e-9:
                        approaching = True
                        break
                    if not (d_now <= 2.0 * d_first) or spent > cap or k >= budget:
                        break
                if not approaching:
                    continue
                for qq in range(nd):
                    x_star[qq] = x_try[qq]
                for ii in range(d):
                    mult[ii, 0] = mult_try[ii, 0]
                    mult[ii, 1] = mult_try[ii, 1]
                info[O_RESIDUAL] = res
                info[O_DISTANCE] = d_first
                info[O_RHO] = rho
                info[O_CAPTURED] = 1.0 if captured else 0.0
                period = q
                resolved = True
            if sat_on_unstable:
                on_unstable += 1
            if not resolved:
                loose = max(0.1 * loose, 1e-6)  # ask for a closer repeat before the next attempt
        if resolved or on_unstable >= 2:
            break
        if candidate == 0 and k >= next_probe and k + n_record <= budget:
            next_probe = k + icfg[I_PROBE_EVERY]
            ok = _window(n, y, regime, n_record, g, model, model_lin, locate, ws, cw, tan1, tan1_new, stats, sec,
                         poincare, logs, 0, bound, basis)
            k += n_record
            work += 2.0 * n_record
            if not ok:
                _mark_unbounded(poincare, final, info, k, work)
                return
            m = _classify_window(n, poincare, n_record, logs, T, fcfg[F_CHAOS_TOL], info)
            if m != M_UNDETERMINED and _period_of(poincare, n_record, min(n_max, n_record // 2), 1e-6) > 0:
                m = M_UNDETERMINED  # the record repeats: a periodic orbit, however its tangent grows
            if m == M_CHAOTIC or m == M_QUASIPERIODIC:
                motion = m
                resolved = True
                break
            info[O_REASON] = R_NONE
            for j in range(n_record):  # keep the ring history continuous
                hist[(k - n_record + 1 + j) % hist_len] = poincare[j]
    if resolved and period > 1:
        q = _minimal_period(n, x_star, period, g, model, model_lin, locate, ws, cw, bound)
        work += period
        if q < period:
            status, res, iters = shoot(n, x_star, q, g, model, model_lin, basis, locate, icfg[I_NEWTON_ITERS],
                                       fcfg[F_NEWTON_TOL], bound, x_try, mult_try)
            work += (iters + 1) * q * (1.0 + d)
            if status == S_CONVERGED:
                period = q
                for qq in range(nd):
                    x_star[qq] = x_try[qq]
                for ii in range(d):
                    mult[ii, 0] = mult_try[ii, 0]
                    mult[ii, 1] = mult_try[ii, 1]
                info[O_RESIDUAL] = res
                info[O_RHO] = math.hypot(mult_try[0, 0], mult_try[0, 1])
    if resolved and period > 0:
        if not _orbit_record(n, x_star, period, g, model, model_lin, locate, ws, cw, stats, sec, poincare, final,
                             bound):
            _mark_unbounded(poincare, final, info, k, work)
            return
        work += period
        info[O_PERIOD] = period
        info[O_MOTION] = M_PERIODIC
        info[O_LYAP] = math.log(info[O_RHO]) / (period * T) if info[O_RHO] > 0 else -np.inf
        info[O_TRANSIENT] = k
        info[O_RECORD] = period
        info[O_WORK] = work
        return
    if not resolved:
        # budget spent: a last recorded window, classified by its evidence
        ok = _window(n, y, regime, n_record, g, model, model_lin, locate, ws, cw, tan1, tan1_new, stats, sec,
                     poincare, logs, 0, bound, basis)
        work += 2.0 * n_record
        if not ok:
            _mark_unbounded(poincare, final, info, k, work)
            return
        k += n_record  # the cell's time is that of its final state, the end of the record
        motion = _classify_window(n, poincare, n_record, logs, T, fcfg[F_CHAOS_TOL], info)
        if _period_of(poincare, n_record, min(n_max, n_record // 2), 1e-6) > 0:
            # the record repeats: the cell sits on a periodic orbit, e.g. a planet-symmetric
            # orbit in its invariant subspace that shooting found unstable to planet-asymmetric
            # perturbations. A growing tangent there is no chaos.
            motion = M_UNDETERMINED
            info[O_REASON] = R_INCONCLUSIVE
        if motion == M_UNDETERMINED and found_unstable:
            info[O_REASON] = R_UNSTABLE_ONLY
        if motion != M_UNDETERMINED and k - n_record < icfg[I_PROBE_START]:
            # a record this early may still be a transient (transient chaos): no verdict
            motion = M_UNDETERMINED
            info[O_REASON] = R_EARLY
    info[O_PERIOD] = 0
    info[O_MOTION] = motion
    info[O_TRANSIENT] = k
    info[O_RECORD] = n_record
    info[O_WORK] = work
    for q in range(nd):
        final[q] = y[q]


@njit(parallel=True, nogil=True, cache=True, error_model="numpy")
def integrate_batch(n, y0, icfg, fcfg, basis, g, model, model_lin, poincare, stats, sec, mult, final, info):
    """Cells in parallel on Numba's threads (no orbit sharing between cells)."""
    literally(n)
    known_pts = np.empty((0, 1, 4 * n))
    known_p = np.zeros(0, dtype=np.int64)
    known_n = np.zeros(1, dtype=np.int64)
    for c in prange(y0.shape[0]):
        integrate_cell(n, y0[c], icfg, fcfg, basis, g, model, model_lin, known_pts, known_p, known_n,
                       poincare[c], stats[c], sec[c], mult[c], final[c], info[c])


@njit(nogil=True, cache=True, error_model="numpy")
def integrate_batch_serial(n, y0, icfg, fcfg, basis, g, model, model_lin, known_pts, known_p, known_n,
                           poincare, stats, sec, mult, final, info):
    """Cells one after another on the calling thread: safe from any number of threads
    (Dask worker threads). Stable orbits found by earlier cells are offered to later
    ones (a cell near one is assigned after Newton confirms it and it is seen to approach)."""
    literally(n)
    nd = 4 * n
    for c in range(y0.shape[0]):
        integrate_cell(n, y0[c], icfg, fcfg, basis, g, model, model_lin, known_pts, known_p, known_n,
                       poincare[c], stats[c], sec[c], mult[c], final[c], info[c])
        per = int(info[c, O_PERIOD])
        if info[c, O_MOTION] == M_PERIODIC and 0 < per <= known_pts.shape[1] and known_n[0] < known_pts.shape[0]:
            new = True
            for a in range(known_n[0]):
                if known_p[a] == per and _matches_cycle(final[c], known_pts[a], per, 1e-6) >= 0:
                    new = False
                    break
            if new:
                a = known_n[0]
                known_p[a] = per
                for j in range(per):
                    for q in range(nd):
                        known_pts[a, j, q] = poincare[c, j, q]
                known_n[0] += 1


@njit(nogil=True, cache=True, error_model="numpy")
def dense_periods(n, y0, count, g, model, model_lin, locate, bound, dense, t0):
    """Dense samples (t, state) over `count` periods from y0 (phase portraits)."""
    literally(n)
    nd = 4 * n
    ws = np.empty((11, nd))
    cw = np.empty((3, 7 * n + 1))
    tan = np.empty((0, nd))
    y = y0.copy()
    regime = np.empty(2 * n, dtype=np.int64)
    _regimes_from_state(n, y, model, regime)
    stats = np.zeros(6 * n + 6)
    sec = np.empty((0, 4))
    n_dense = 0
    if dense.shape[0] > 0:
        dense[0, 0] = t0
        for q in range(nd):
            dense[0, 1 + q] = y[q]
        n_dense = 1
    T = model[P_T]
    for j in range(count):
        n_dense = _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, tan, tan, False, stats, sec, j,
                                  dense, n_dense, t0 + j * T)
        if not _bounded(y, bound):
            break
    return n_dense


@njit(nogil=True, cache=True, error_model="numpy")
def shoot_one(n, x0, p, g, model, model_lin, basis, locate, max_iter, tol, bound, x_out, mult_out):
    literally(n)
    return shoot(n, x0, p, g, model, model_lin, basis, locate, max_iter, tol, bound, x_out, mult_out)


@njit(nogil=True, cache=True, error_model="numpy")
def monodromy_one(n, x0, p, g, model, model_lin, locate, bound, out):
    literally(n)
    return monodromy(n, x0, p, g, model, model_lin, locate, bound, out)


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


@njit(nogil=True, cache=True, error_model="numpy")
def poincare_periods(n, y0, count, g, model, model_lin, locate, bound, out):
    """The states at t = k T, k = 1..count, from y0 (a transient replayed as the kernel ran
    it: regimes carried across periods, no tangents). Returns the periods done (fewer if
    the state left the bound)."""
    literally(n)
    nd = 4 * n
    ws = np.empty((11, nd))
    cw = np.empty((3, 7 * n + 1))
    no_tan = np.empty((0, nd))
    y = y0.copy()
    regime = np.empty(2 * n, dtype=np.int64)
    _regimes_from_state(n, y, model, regime)
    for k in range(count):
        _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, no_tan, no_tan, False, np.empty(0),
                        np.empty((0, 4)), k, np.empty((0, nd + 1)), 0, 0.0)
        for q in range(nd):
            out[k, q] = y[q]
        if not _bounded(y, bound):
            return k + 1
    return count
