"""One cell, from its initial value to its verdict with evidence, and batches of cells.

A cell is integrated by brute force (a fixed transient, then one recorded window) or by the
shooting method: an adaptive transient during which a repeating Poincare sequence (or the
nearness of a stable orbit an earlier cell found) proposes a period, Newton confirms an
orbit of that period, and the cell is seen to approach it; without a period, recorded
windows (probes) look for positive evidence of chaos or quasi-periodicity. A cell that
reaches its budget gets a last window classified by its evidence."""

from __future__ import annotations

import math

import numpy as np
from numba import literally

from .cache import kernel
from .classify import _classify_window, _lyapunov_of, _period_of, _recent_period, _window
from .events import _regimes_from_state
from .layout import (L_END, L_FOUND_UNSTABLE, L_K, L_LOOSE, L_NEXT_CHECK, L_NEXT_PROBE, L_ON_UNSTABLE, L_WORK,
                     N_LANE_FLOAT, N_LANE_INT, F_CAPTURE, F_CHAOS_TOL, F_ES_TOL, F_NEWTON_TOL, F_PERIOD_TOL, F_SHOOT_TOL, F_VERIFY_FACTOR,
                     I_BUDGET, I_CHECK_EVERY, I_EARLY_STOP, I_ES_MIN, I_LOCATE, I_METHOD, I_N_MAX, I_N_MIN,
                     I_N_RECORD, I_NEWTON_ITERS, I_PROBE_EVERY, I_PROBE_START, I_TORUS_LOOK, M_CHAOTIC, M_PERIODIC,
                     M_QUASIPERIODIC, M_UNBOUNDED, M_UNDETERMINED, METHOD_FIXED, N_WS, O_CAPTURED, O_DISTANCE,
                     O_LYAP, O_LYAP_ERR, O_MOTION, O_PERIOD, O_REASON, O_RECORD, O_RESIDUAL, O_RHO, O_TRANSIENT,
                     O_WORK, P_BOUND, P_T, R_EARLY, R_INCONCLUSIVE, R_NONE, R_UNSTABLE_ONLY, S_CONVERGED,
                     n_coefficients)
from .linalg import _bounded, _distance, _scale_of
from .newton import _minimal_period, shoot
from .record import _reset_stats
from .step import _advance_period, _periods, _transient_period

# outcome of a stage that can lose the state beyond the divergence bound
UNBOUNDED_STAGE = -1
# a probe's record undetermined but recurrent: inconclusive exponent, no repeat (_probe)
PROBE_RECURRENT = -2

@kernel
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
        _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, tan, tan, np.bool_(True), stats, sec, j,
                        empty_dense, np.int64(0), 0.0)
        if not _bounded(y, bound):
            return False
    for j in range(poincare.shape[0]):
        for q in range(nd):
            poincare[j, q] = cycle[(j + 1) % p, q]  # record point j is the state after period j
    for q in range(nd):
        final[q] = cycle[poincare.shape[0] % p, q]
    return True


@kernel
def _matches_cycle(x, pts, p, tol):
    """Index of the cycle point within tol * scale of x, or -1."""
    scale = _scale_of(x)
    for j in range(p):
        if _distance(x, pts[j]) <= tol * scale:
            return j
    return -1


@kernel
def _mark_unbounded(poincare, final, info, k, work):
    poincare[:, :] = np.nan
    final[:] = np.nan
    info[O_PERIOD] = 0
    info[O_MOTION] = M_UNBOUNDED
    info[O_TRANSIENT] = k
    info[O_WORK] = work


@kernel
def _clear_results(info, mult):
    for i in range(info.shape[0]):
        info[i] = 0.0
    info[O_LYAP] = np.nan
    info[O_LYAP_ERR] = np.nan
    info[O_RESIDUAL] = np.nan
    info[O_DISTANCE] = np.nan
    info[O_RHO] = np.nan
    for i in range(mult.shape[0]):
        mult[i, 0] = np.nan
        mult[i, 1] = np.nan


@kernel
def _finish_record(n, y, motion, k, n_record, work, final, info):
    """A cell that ends on a recorded window: its verdict, times and final state."""
    info[O_PERIOD] = 0
    info[O_MOTION] = motion
    info[O_TRANSIENT] = k
    info[O_RECORD] = n_record
    info[O_WORK] = work
    for q in range(4 * n):
        final[q] = y[q]


@kernel
def _brute_force_after(ok, n, y, regime, icfg, fcfg, basis, g, model, model_lin, ws, cw, hist, poincare, stats, sec,
                       final, info, st, fst, tmp):
    """After transient period st[L_K] (ok: within the bound): the early stop, and once the
    transient is over one record whose repetition or evidence classifies the cell.
    Returns True when the cell is done."""
    k = st[L_K]
    work = fst[L_WORK]
    if not ok:
        _mark_unbounded(poincare, final, info, k, work)
        return True
    n_tr = icfg[I_N_MIN]
    if icfg[I_EARLY_STOP] != 0 and st[L_END] == n_tr and k >= icfg[I_ES_MIN]:
        per = _recent_period(hist, k, icfg[I_N_MAX], fcfg[F_ES_TOL])
        if per > 0:
            st[L_END] = k + ((n_tr - k) % per)
    if k < st[L_END]:
        return False
    _brute_force_finish(n, y, regime, icfg, fcfg, basis, g, model, model_lin, ws, cw, poincare, stats, sec, final,
                        info, k, work, tmp)
    return True


@kernel
def _brute_force_finish(n, y, regime, icfg, fcfg, basis, g, model, model_lin, ws, cw, poincare, stats, sec, final,
                        info, k, work, tmp):
    """The record after a fixed transient (optionally ended early by a strict repeat)."""
    T = model[P_T]
    n_record = icfg[I_N_RECORD]
    n_max = icfg[I_N_MAX]
    tan1, tan1_new, logs = tmp[0], tmp[1], tmp[2]
    if not _window(n, y, regime, n_record, g, model, model_lin, icfg[I_LOCATE] != 0, ws, cw, tan1, tan1_new, stats,
                   sec, poincare, logs, np.int64(0), model[P_BOUND], basis):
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
    _finish_record(n, y, motion, k, n_record, work, final, info)
    info[O_PERIOD] = per


@kernel
def _candidate_period(y, hist, k, n_max, loose, capture, known_pts, known_p, known_n):
    """(period, captured): the period of the loose repeat of the recent Poincare points, or
    that of a known stable orbit the state is within `capture` of; (0, False) if neither."""
    candidate = _recent_period(hist, k, n_max, loose)
    if candidate > 0:
        return candidate, False
    scale = _scale_of(y)
    for a in range(known_n[0]):
        pa = known_p[a]
        for j in range(pa):
            if _distance(y, known_pts[a, j]) <= capture * scale:
                return pa, True
    return 0, False


@kernel
def _approaches(n, y, regime, x_orbit, rho, q, span, k, budget, verify_factor, g, model, model_lin, locate, ws,
                cw):
    """Whether the cell is seen converging to the stable orbit through x_orbit: its distance
    must fall by verify_factor (in spans of the loose repeat, so a spiral's rotation does not
    mask the approach) within a few times the contraction time the multipliers predict. Near
    a stable orbit with a small basin a trajectory can pass close by and leave (Sect. 4.2's
    sieve-like basins): passing close is no evidence. Returns (1 | 0 | UNBOUNDED_STAGE,
    periods completed within the bound, the distance at the start)."""
    no_tan = np.empty((0, 4 * n))
    bound = model[P_BOUND]
    length = max(span, q)
    d_first = _distance(y, x_orbit) / _scale_of(x_orbit)
    rate = -math.log(max(rho, 1e-300)) / q  # contraction per period
    cap = 4.0 * math.log(1.0 / verify_factor) / max(rate, 1e-12) + 2 * length
    spent = 0
    while True:
        if not _periods(n, y, regime, length, g, model, model_lin, locate, ws, cw, no_tan, no_tan, bound):
            return UNBOUNDED_STAGE, spent, d_first
        spent += length
        d_now = _distance(y, x_orbit) / _scale_of(x_orbit)
        if d_now <= verify_factor * d_first or d_now <= 1e-9:
            return 1, spent, d_first
        if not (d_now <= 2.0 * d_first) or spent > cap or k + spent >= budget:
            return 0, spent, d_first


SITTING_GROWTH = 1e3  # growth over one check interval that a sitting cell must have resisted


@kernel
def _confirm_orbit(n, y, regime, candidate, captured, k, icfg, fcfg, basis, g, model, model_lin, ws, cw, x_star,
                   mult, x_try, mult_try, info):
    """Newton on every divisor q of the candidate period (doubled when a multiplier passed
    through -1); the first stable orbit the cell is seen approaching is the cell's (x_star,
    mult, info). Returns (period or 0 | UNBOUNDED_STAGE, periods integrated, work, an
    unstable orbit converged, the cell sat on one within early_stop_tol)."""
    d = basis.shape[0]
    bound = model[P_BOUND]
    locate = icfg[I_LOCATE] != 0
    n_max = icfg[I_N_MAX]
    budget = icfg[I_BUDGET]
    work = 0.0
    spent = 0
    found_unstable = False
    sat_on_unstable = False
    span = candidate
    q = 0
    while q < candidate:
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
            # sitting within early_stop_tol proves an invariant set only if the instability would
            # have shown between two checks: 1e-8 grown by rho^check_every to >= 1e-5. Next to a
            # weakly unstable orbit (rho 1.02 just past a period doubling: 1.37x in 16 periods)
            # the cell is still leaving it, towards the attractor a longer run settles on
            if (_distance(y, x_try) <= fcfg[F_ES_TOL] * _scale_of(x_try)
                    and rho ** icfg[I_CHECK_EVERY] >= SITTING_GROWTH):
                sat_on_unstable = True
            # a multiplier through -1: the attractor nearby may have twice the period
            if mult_try[0, 1] == 0.0 and mult_try[0, 0] < -1.0 and q == candidate and 2 * candidate <= n_max:
                candidate = 2 * candidate
                span = candidate
            continue
        seen, periods, d_first = _approaches(n, y, regime, x_try, rho, q, span, k + spent, budget,
                                             fcfg[F_VERIFY_FACTOR], g, model, model_lin, locate, ws, cw)
        spent += periods
        work += periods
        if seen == UNBOUNDED_STAGE:
            return UNBOUNDED_STAGE, spent, work, found_unstable, sat_on_unstable
        if seen == 0:
            continue
        for qq in range(4 * n):
            x_star[qq] = x_try[qq]
        for ii in range(d):
            mult[ii, 0] = mult_try[ii, 0]
            mult[ii, 1] = mult_try[ii, 1]
        info[O_RESIDUAL] = res
        info[O_DISTANCE] = d_first
        info[O_RHO] = rho
        info[O_CAPTURED] = 1.0 if captured else 0.0
        return q, spent, work, found_unstable, sat_on_unstable
    return 0, spent, work, found_unstable, sat_on_unstable


@kernel
def _probe(n, y, regime, k, icfg, fcfg, basis, g, model, model_lin, ws, cw, hist, poincare, stats, sec, logs, info):
    """A recorded window during the transient: CHAOTIC or QUASIPERIODIC on positive evidence
    (never for a record that repeats: a periodic orbit, however its tangent grows), else
    UNDETERMINED with the window's Poincare points added to the ring history (k is the
    period at the window's end). Returns the motion code, PROBE_RECURRENT for an undetermined
    record that is recurrent (an inconclusive exponent, no repeat), or UNBOUNDED_STAGE."""
    nd = 4 * n
    n_record = icfg[I_N_RECORD]
    n_max = icfg[I_N_MAX]
    tan1 = np.empty((1, nd))
    tan1_new = np.empty((1, nd))
    if not _window(n, y, regime, n_record, g, model, model_lin, icfg[I_LOCATE] != 0, ws, cw, tan1, tan1_new, stats,
                   sec, poincare, logs, np.int64(0), model[P_BOUND], basis):
        return UNBOUNDED_STAGE
    m = _classify_window(n, poincare, n_record, logs, model[P_T], fcfg[F_CHAOS_TOL], info)
    repeating = _period_of(poincare, n_record, min(n_max, n_record // 2), 1e-6) > 0
    if m != M_UNDETERMINED and repeating:
        m = M_UNDETERMINED
    if m == M_CHAOTIC or m == M_QUASIPERIODIC:
        return m
    # neither chaotic nor contracting nor repeating: a record that keeps recurring
    recurrent = m == M_UNDETERMINED and info[O_REASON] == R_INCONCLUSIVE and not repeating
    info[O_REASON] = R_NONE
    hist_len = hist.shape[0]
    for j in range(n_record):  # keep the ring history continuous
        hist[(k - n_record + 1 + j) % hist_len] = poincare[j]
    return PROBE_RECURRENT if recurrent else M_UNDETERMINED


@kernel
def _minimal_orbit(n, x_star, period, icfg, fcfg, basis, g, model, model_lin, ws, cw, mult, x_try, mult_try, info):
    """Newton on P^p also converges to fixed points of P^q for q dividing p (e.g. a period-1
    focus that rotates by ~2 pi / p): the orbit is re-solved at its minimal period. Returns
    (period, work)."""
    d = basis.shape[0]
    bound = model[P_BOUND]
    locate = icfg[I_LOCATE] != 0
    q = _minimal_period(n, x_star, period, g, model, model_lin, locate, ws, cw, bound)
    work = float(period)
    if q < period:
        status, res, iters = shoot(n, x_star, q, g, model, model_lin, basis, locate, icfg[I_NEWTON_ITERS],
                                   fcfg[F_NEWTON_TOL], bound, x_try, mult_try)
        work += (iters + 1) * q * (1.0 + d)
        if status == S_CONVERGED:
            period = q
            for qq in range(4 * n):
                x_star[qq] = x_try[qq]
            for ii in range(d):
                mult[ii, 0] = mult_try[ii, 0]
                mult[ii, 1] = mult_try[ii, 1]
            info[O_RESIDUAL] = res
            info[O_RHO] = math.hypot(mult_try[0, 0], mult_try[0, 1])
    return period, work


@kernel
def _shooting_after(ok, n, y, regime, icfg, fcfg, basis, g, model, model_lin, known_pts, known_p, known_n, ws, cw,
                    hist, poincare, stats, sec, mult, final, info, st, fst, tmp):
    """After transient period st[L_K] (ok: within the bound) of the adaptive transient: the
    check (every check_every periods from n_min) with Newton on a candidate period, the
    probe (every probe_every periods from probe_start), and at the end the cell's orbit
    record or its last window. Returns True when the cell is done."""
    n_record = icfg[I_N_RECORD]
    budget = icfg[I_BUDGET]
    k = st[L_K]
    work = fst[L_WORK]
    if not ok:
        _mark_unbounded(poincare, final, info, k, work)
        return True
    x_star, x_try, mult_try = tmp[3], tmp[4], tmp[5]
    candidate = 0
    period = 0
    if k >= st[L_NEXT_CHECK]:
        st[L_NEXT_CHECK] = k + max(1, icfg[I_CHECK_EVERY])
        candidate, captured = _candidate_period(y, hist, k, icfg[I_N_MAX], fst[L_LOOSE], fcfg[F_CAPTURE], known_pts,
                                                known_p, known_n)
        if candidate > 0:
            period, spent, cost, unstable, sat = _confirm_orbit(
                n, y, regime, candidate, captured, k, icfg, fcfg, basis, g, model, model_lin, ws, cw, x_star,
                mult, x_try, mult_try, info)
            k += spent
            work += cost
            if period == UNBOUNDED_STAGE:
                _mark_unbounded(poincare, final, info, k, work)
                return True
            if unstable:
                st[L_FOUND_UNSTABLE] = 1
            if sat:
                st[L_ON_UNSTABLE] += 1
            if period == 0:
                fst[L_LOOSE] = max(0.1 * fst[L_LOOSE], 1e-6)  # ask for a closer repeat before the next attempt
    if period > 0 or st[L_ON_UNSTABLE] >= 2:
        _shooting_finish(n, y, regime, period, k, work, st[L_FOUND_UNSTABLE] != 0, icfg, fcfg, basis, g, model,
                         model_lin, ws, cw, poincare, stats, sec, mult, final, info, tmp)
        return True
    if candidate == 0 and k >= st[L_NEXT_PROBE] and k + n_record <= budget:
        st[L_NEXT_PROBE] = k + icfg[I_PROBE_EVERY]
        k += n_record
        work += 2.0 * n_record
        m = _probe(n, y, regime, k, icfg, fcfg, basis, g, model, model_lin, ws, cw, hist, poincare, stats, sec,
                   tmp[2], info)
        if m == UNBOUNDED_STAGE:
            _mark_unbounded(poincare, final, info, k, work)
            return True
        if m == PROBE_RECURRENT and st[L_FOUND_UNSTABLE] != 0 and icfg[I_TORUS_LOOK] != 0:
            # only unstable orbits found, and a record that neither contracts, grows nor repeats:
            # a cell circling an unstable orbit on an invariant curve (past a Neimark-Sacker
            # point), which shooting never captures; the torus test is the caller's
            # (pgtcore.evaluate._torus_candidates), which goes on to the budget if it fails
            info[O_REASON] = R_UNSTABLE_ONLY
            _finish_record(n, y, M_UNDETERMINED, k, n_record, work, final, info)
            return True
        if m != M_UNDETERMINED and m != PROBE_RECURRENT:
            _finish_record(n, y, m, k, n_record, work, final, info)
            return True
    st[L_K] = k
    fst[L_WORK] = work
    if k >= budget:
        _shooting_finish(n, y, regime, np.int64(0), k, work, st[L_FOUND_UNSTABLE] != 0, icfg, fcfg, basis, g, model,
                         model_lin, ws, cw, poincare, stats, sec, mult, final, info, tmp)
        return True
    return False


@kernel
def _shooting_finish(n, y, regime, period, k, work, found_unstable, icfg, fcfg, basis, g, model, model_lin, ws, cw,
                     poincare, stats, sec, mult, final, info, tmp):
    """The cell's orbit record (period > 0, x_star = tmp[3]) or, with the budget spent or
    the cell sitting on an unstable orbit, a last window judged by its evidence."""
    T = model[P_T]
    bound = model[P_BOUND]
    locate = icfg[I_LOCATE] != 0
    n_record = icfg[I_N_RECORD]
    n_max = icfg[I_N_MAX]
    tan1, tan1_new, logs, x_star, x_try, mult_try = tmp
    if period > 1:
        period, cost = _minimal_orbit(n, x_star, period, icfg, fcfg, basis, g, model, model_lin, ws, cw, mult, x_try,
                                      mult_try, info)
        work += cost
    if period > 0:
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
    ok = _window(n, y, regime, n_record, g, model, model_lin, locate, ws, cw, tan1, tan1_new, stats, sec, poincare,
                 logs, np.int64(0), bound, basis)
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
    _finish_record(n, y, motion, k, n_record, work, final, info)


@kernel
def cell_scratch(n, icfg, d):
    """Per-call scratch of the cell stages: (tan1, tan1_new, logs, x_star, x_try, mult_try)."""
    nd = 4 * n
    return (np.empty((1, nd)), np.empty((1, nd)), np.empty(icfg[I_N_RECORD]), np.empty(nd), np.empty(nd),
            np.empty((d, 2)))


@kernel
def cell_begin(n, y0, y, regime, icfg, fcfg, basis, g, model, model_lin, ws, cw, poincare, stats, sec, mult, final,
               info, st, fst, tmp):
    """Load a cell: its state and regimes, cleared results and the stage counters (layout
    L_*). Returns True if the cell is already done (a fixed method without transient)."""
    _clear_results(info, mult)
    for q in range(4 * n):
        y[q] = y0[q]
    _regimes_from_state(n, y, model, regime)
    for i in range(st.shape[0]):
        st[i] = 0
    fst[L_WORK] = 0.0
    fst[L_LOOSE] = fcfg[F_SHOOT_TOL]
    st[L_NEXT_CHECK] = icfg[I_N_MIN]
    st[L_NEXT_PROBE] = icfg[I_PROBE_START]
    st[L_END] = icfg[I_N_MIN]
    if icfg[I_METHOD] == METHOD_FIXED:
        if st[L_END] <= 0:
            _brute_force_finish(n, y, regime, icfg, fcfg, basis, g, model, model_lin, ws, cw, poincare, stats, sec,
                                final, info, np.int64(0), 0.0, tmp)
            return True
    elif icfg[I_BUDGET] <= 0:
        _shooting_finish(n, y, regime, np.int64(0), np.int64(0), 0.0, np.bool_(False), icfg, fcfg, basis, g, model,
                         model_lin, ws, cw, poincare, stats, sec, mult, final, info, tmp)
        return True
    return False


@kernel
def cell_after(ok, n, y, regime, icfg, fcfg, basis, g, model, model_lin, known_pts, known_p, known_n, ws, cw, hist,
               poincare, stats, sec, mult, final, info, st, fst, tmp):
    """What follows transient period st[L_K] of a cell, by method; True when it is done."""
    if icfg[I_METHOD] == METHOD_FIXED:
        return _brute_force_after(ok, n, y, regime, icfg, fcfg, basis, g, model, model_lin, ws, cw, hist, poincare,
                                  stats, sec, final, info, st, fst, tmp)
    return _shooting_after(ok, n, y, regime, icfg, fcfg, basis, g, model, model_lin, known_pts, known_p, known_n, ws,
                           cw, hist, poincare, stats, sec, mult, final, info, st, fst, tmp)


@kernel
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
    ws = np.empty((N_WS, nd))
    cw = np.empty((3, n_coefficients(n)))
    y = np.empty(nd)
    regime = np.empty(2 * n, dtype=np.int64)
    hist = np.empty((2 * icfg[I_N_MAX] + 2, nd))
    st = np.zeros(N_LANE_INT, dtype=np.int64)
    fst = np.zeros(N_LANE_FLOAT)
    tmp = cell_scratch(n, icfg, basis.shape[0])
    locate = icfg[I_LOCATE] != 0
    bound = model[P_BOUND]
    done = cell_begin(n, y0, y, regime, icfg, fcfg, basis, g, model, model_lin, ws, cw, poincare, stats, sec, mult,
                      final, info, st, fst, tmp)
    while not done:
        st[L_K] += 1
        fst[L_WORK] += 1.0
        ok = _transient_period(n, y, regime, g, model, model_lin, locate, ws, cw, hist, st[L_K], bound)
        done = cell_after(ok, n, y, regime, icfg, fcfg, basis, g, model, model_lin, known_pts, known_p, known_n, ws,
                          cw, hist, poincare, stats, sec, mult, final, info, st, fst, tmp)


@kernel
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
