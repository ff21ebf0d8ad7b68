"""Time stepping: one grid step with every contact switch located (the state and its
tangents), one excitation period, plain runs of periods, and the dense and stroboscopic
outputs built on them. A mesh's regime is held fixed over a step and switched only at a
located crossing, so the right-hand side is smooth inside a step."""

from __future__ import annotations

import numpy as np
from numba import literally

from .cache import kernel
from .events import _earliest_crossing, _regimes_from_state, _saltation, _violation
from .layout import (CW_END, CW_MID, CW_START, MAX_EVENTS_PER_STEP, N_WS, P_D1, P_D2, P_T, ST_PI_B, ST_PI_S,
                     ST_SECTIONS, W_CROSS, W_FR, W_FS, W_K1, W_K2, W_K3, W_K4, W_TMP, W_YNEW, n_coefficients, n_stats)
from .linalg import _bounded
from .record import _record
from .rhs import _rk4, _tangent_step, coefficients_at, tangent_buffer


@kernel
def _advance_step(n, y, regime, s, g, model, model_lin, T, locate, ws, cw, tan, tan_new, lanes, recording, stats,
                  sec, period_index, dense, n_dense, t_base):
    """Advance `y` (and the tangent rows `tan`) over grid step `s`, locating every contact
    switch; returns the number of dense samples written."""
    literally(n)
    grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs, offsets = g
    nd = 4 * n
    ynew = ws[W_YNEW]
    cross_th = ws[W_CROSS]
    c0, cm, c1 = cw[CW_START], cw[CW_MID], cw[CW_END]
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
        _rk4(n, y, h, ca, cmid, cb, regime, model, ws[W_K1], ws[W_K2], ws[W_K3], ws[W_K4], ws[W_TMP], ws[W_FS], ws[W_FR], ynew)
        if not locate:  # reference mode: regimes re-read from the state after each step
            if recording:
                _record(n, y, ynew, h, regime, model, stats)
            if n_tan > 0:
                _tangent_step(n, tan, tan_new, h, ca, cmid, cb, regime, model_lin, ws, lanes)
                tan[:, :] = tan_new
            for q in range(nd):
                y[q] = ynew[q]
            _regimes_from_state(n, y, model, regime)
            break
        th_min, m_min = _earliest_crossing(n, y, ynew, regime, h, model[P_D1], model[P_D2], cross_th, cross_to)
        if m_min < 0 or events >= MAX_EVENTS_PER_STEP:
            if recording:
                _record(n, y, ynew, h, regime, model, stats)
            if n_tan > 0:
                _tangent_step(n, tan, tan_new, h, ca, cmid, cb, regime, model_lin, ws, lanes)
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
                _rk4(n, y, h_e, c0, cm, c1, regime, model, ws[W_K1], ws[W_K2], ws[W_K3], ws[W_K4], ws[W_TMP], ws[W_FS], ws[W_FR], ynew)
                ca, cmid, cend = c0, cm, c1
            else:
                tau_e = tau_b
                h_e = h
                cend = cb
            if recording:
                _record(n, y, ynew, h_e, regime, model, stats)
            if n_tan > 0:
                _tangent_step(n, tan, tan_new, h_e, ca, cmid, cend, regime, model_lin, ws, lanes)
                tan[:, :] = tan_new
            for q in range(nd):
                y[q] = ynew[q]
            tau_a = tau_e
        else:
            coefficients_at(n, tau_a, piece, wrap, breaks, coeffs, offsets, model, c0)
            cend = c0
        if recording and cross_th[0] <= th_min + 1e-12:
            pi_s = regime[0] == 1 or cross_to[0] == 1
            stats[6 * n + (ST_PI_S if pi_s else ST_PI_B)] += 1.0
            w = int(stats[6 * n + ST_SECTIONS])
            if w < sec.shape[0]:
                sec[w, 0] = 1.0 if pi_s else -1.0
                sec[w, 1] = period_index
                sec[w, 2] = tau_a
                sec[w, 3] = y[n]
            stats[6 * n + ST_SECTIONS] += 1.0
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


@kernel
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
    ynew = ws[W_YNEW]
    n_tan = tan.shape[0]
    lanes = tangent_buffer(n, n_tan)
    want_dense = dense.shape[0] > 0
    for s in range(grid_tau0.shape[0]):
        if not locate:
            n_dense = _advance_step(n, y, regime, s, g, model, model_lin, T, locate, ws, cw, tan, tan_new, lanes, recording,
                                    stats, sec, period_index, dense, n_dense, t_base)
            continue
        h = grid_dtau[s] * T
        _rk4(n, y, h, table[s, 0], table[s, 1], table[s, 2], regime, model, ws[0], ws[1], ws[2], ws[3], ws[4],
             ws[W_FS], ws[W_FR], ynew)
        crossed = False
        for i in range(n):
            r, _ = _violation(ynew[i], regime[i], d1)
            r2, _ = _violation(ynew[2 * n + i], regime[n + i], d2)
            if r != regime[i] or r2 != regime[n + i]:
                crossed = True
        if crossed:
            n_dense = _advance_step(n, y, regime, s, g, model, model_lin, T, locate, ws, cw, tan, tan_new, lanes, recording,
                                    stats, sec, period_index, dense, n_dense, t_base)
            continue
        if recording:
            _record(n, y, ynew, h, regime, model, stats)
        if n_tan > 0:
            _tangent_step(n, tan, tan_new, h, table[s, 0], table[s, 1], table[s, 2], regime, model_lin, ws, lanes)
            tan[:, :] = tan_new
        for q in range(nd):
            y[q] = ynew[q]
        if want_dense and n_dense < dense.shape[0]:
            dense[n_dense, 0] = t_base + (grid_tau0[s] + grid_dtau[s]) * T
            for q in range(nd):
                dense[n_dense, 1 + q] = y[q]
            n_dense += 1
    return n_dense


@kernel
def _periods(n, y, regime, count, g, model, model_lin, locate, ws, cw, tan, tan_new, bound):
    """`count` plain periods (no recording); False if the state left the bound."""
    empty_sec = np.empty((0, 4))
    empty_dense = np.empty((0, 4 * n + 1))
    dummy = np.zeros(n_stats(n))
    for j in range(count):
        _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, tan, tan_new, np.bool_(False), dummy,
                        empty_sec, j, empty_dense, np.int64(0), 0.0)
        if not _bounded(y, bound):
            return False
    return True


@kernel
def _transient_period(n, y, regime, g, model, model_lin, locate, ws, cw, hist, k, bound):
    """Period k of the transient (no recording); its Poincare point goes into the ring
    history. False if the state left the bound."""
    nd = 4 * n
    no_tan = np.empty((0, nd))
    _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, no_tan, no_tan, np.bool_(False), np.empty(0),
                    np.empty((0, 4)), k, np.empty((0, nd + 1)), np.int64(0), 0.0)
    if not _bounded(y, bound):
        return False
    hist[k % hist.shape[0]] = y
    return True


@kernel
def dense_periods(n, y0, count, g, model, model_lin, locate, bound, dense, t0):
    """Dense samples (t, state) over `count` periods from y0 (phase portraits)."""
    literally(n)
    nd = 4 * n
    ws = np.empty((N_WS, nd))
    cw = np.empty((3, n_coefficients(n)))
    tan = np.empty((0, nd))
    y = y0.copy()
    regime = np.empty(2 * n, dtype=np.int64)
    _regimes_from_state(n, y, model, regime)
    stats = np.zeros(n_stats(n))
    sec = np.empty((0, 4))
    n_dense = 0
    if dense.shape[0] > 0:
        dense[0, 0] = t0
        for q in range(nd):
            dense[0, 1 + q] = y[q]
        n_dense = 1
    T = model[P_T]
    for j in range(count):
        n_dense = _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, tan, tan, np.bool_(False), stats,
                                  sec, j, dense, n_dense, t0 + j * T)
        if not _bounded(y, bound):
            break
    return n_dense


@kernel
def poincare_periods(n, y0, count, g, model, model_lin, locate, bound, out):
    """The states at t = k T, k = 1..count, from y0 (a transient replayed as the kernel ran
    it: regimes carried across periods, no tangents). Returns the periods done (fewer if
    the state left the bound)."""
    literally(n)
    nd = 4 * n
    ws = np.empty((N_WS, nd))
    cw = np.empty((3, n_coefficients(n)))
    no_tan = np.empty((0, nd))
    y = y0.copy()
    regime = np.empty(2 * n, dtype=np.int64)
    _regimes_from_state(n, y, model, regime)
    for k in range(count):
        _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, no_tan, no_tan, np.bool_(False), np.empty(0),
                        np.empty((0, 4)), k, np.empty((0, nd + 1)), np.int64(0), 0.0)
        for q in range(nd):
            out[k, q] = y[q]
        if not _bounded(y, bound):
            return k + 1
    return count
