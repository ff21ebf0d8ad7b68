"""Where the lockstep kernel's time goes, against the scalar kernel, on one workload
(default: Table 1, omega 2.7, eps 0.02, contact loss). Every number measured in this run.

The parts are timed by subtraction of loops that run the same periods on the same cells:
  vector  : the RK4 steps only (rk4_lanes for lockstep, _rk4 for scalar), state advanced
  + check : the regime check after every step and the masked merge (no redo)
  full    : the kernel's own period (K.lockstep_period / the scalar _advance_period)
so check = (+ check) - vector and redo = full - (+ check); a counting copy gives the redo
count. The redo is also timed alone on the recorded (state, step) pairs of the run.

Run: .venv/bin/python bench/lockstep_profile.py [--lanes 16] [--periods 100] [--workload table1|sect42]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import pgtcore  # noqa: E402
from pgtcore import _kernel as K  # noqa: E402
from pgtcore._kernel.events import _violation  # noqa: E402
from pgtcore._kernel.lockstep import _coefficients_interleaved, _redo_lane  # noqa: E402
from pgtcore._kernel.rhs import _rk4, coefficients_at  # noqa: E402
from pgtcore._kernel.step import _advance_period, _advance_step  # noqa: E402
from pgtcore.integration import Integration, prepare  # noqa: E402

WORKLOADS = {"table1": pgtcore.Params(omega=2.7, eps1=0.02, eps2=0.02),
             "sect42": pgtcore.Params(omega=4.4, eps1=0.14, eps2=0.14, F1=0.1, F2=0.1)}


@njit(nogil=True)
def _lanes_parts(n, w, Y, R, g, model, periods, mode, lw, fs, fr, sums, crossed):
    """mode 0: vector steps only; 1: + the regime check and the merge (no redo)."""
    grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs, offsets = g
    nd = 4 * n
    T = model[K.P_T]
    d1 = model[K.P_D1]
    d2 = model[K.P_D2]
    ynew = lw[5]
    hits = 0
    for _ in range(periods):
        for s in range(grid_tau0.shape[0]):
            h = grid_dtau[s] * T
            K.rk4_lanes(n, w, Y, h, table[s, 0], table[s, 1], table[s, 2], R, model, lw, fs, fr, sums)
            if mode == 0:
                for q in range(nd):
                    for lane in range(w):
                        Y[q, lane] = ynew[q, lane]
                continue
            for lane in range(w):
                crossed[lane] = 0
            for i in range(n):
                for lane in range(w):
                    x = ynew[i, lane]
                    r = R[i, lane]
                    out_s = (r == 1 and x < d1) or (r == -1 and x > -d1) or (r == 0 and (x > d1 or x < -d1))
                    x = ynew[2 * n + i, lane]
                    r = R[n + i, lane]
                    out_r = (r == 1 and x < d2) or (r == -1 and x > -d2) or (r == 0 and (x > d2 or x < -d2))
                    if out_s or out_r:
                        crossed[lane] = 1
            any_crossed = False
            for lane in range(w):
                if crossed[lane] != 0:
                    any_crossed = True
            if any_crossed:
                hits += 1
            for q in range(nd):
                for lane in range(w):
                    Y[q, lane] = Y[q, lane] if crossed[lane] != 0 else ynew[q, lane]
            for q in range(nd):  # keep the lanes moving: the vector state (no redo)
                for lane in range(w):
                    Y[q, lane] = ynew[q, lane]
    return hits


@njit(nogil=True)
def _lanes_run(n, y0, w, g, model, model_lin, periods, mode):
    """All cells, `w` lanes at a time, `periods` periods: mode 0 / 1 as `_lanes_parts`, 2 the
    kernel's lockstep_period, 3 the previous kernel's period (every redo by the scalar
    _advance_step, after a branchy mask and a masked merge). Returns the end states."""
    nd = 4 * n
    cells = y0.shape[0]
    out = np.empty((cells, nd))
    d1 = model[K.P_D1]
    d2 = model[K.P_D2]
    for a in range(0, cells, w):
        width = min(w, cells - a)
        Y = np.empty((nd, width))
        R = np.empty((2 * n, width), dtype=np.int64)
        for lane in range(width):
            for q in range(nd):
                Y[q, lane] = y0[a + lane, q]
            for i in range(n):
                x = Y[i, lane]
                R[i, lane] = 1 if x >= d1 else (-1 if x <= -d1 else 0)
                x = Y[2 * n + i, lane]
                R[n + i, lane] = 1 if x >= d2 else (-1 if x <= -d2 else 0)
        lw = np.empty((6, nd, width))
        fs = np.empty((n, width))
        fr = np.empty((n, width))
        sums = np.empty((3, width))
        crossed = np.zeros(width, dtype=np.int64)
        y1 = np.empty(nd)
        r1 = np.empty(2 * n, dtype=np.int64)
        ws = np.empty((K.N_WS, nd))
        cw = np.empty((3, K.n_coefficients(n)))
        if mode == 2:
            for _ in range(periods):
                K.lockstep_period(n, width, Y, R, g, model, lw, fs, fr, sums, crossed, y1, r1, ws, cw)
        elif mode == 3:
            keep_y = np.empty((0, nd))
            keep_r = np.empty((0, 2 * n), dtype=np.int64)
            keep_s = np.empty(0, dtype=np.int64)
            per_step = np.zeros(width + 1, dtype=np.int64)
            _count_redos(n, width, Y, R, g, model, model_lin, periods, lw, fs, fr, sums, crossed, y1, r1, ws, cw,
                         keep_y, keep_r, keep_s, per_step)
        else:
            _lanes_parts(n, width, Y, R, g, model, periods, mode, lw, fs, fr, sums, crossed)
        for lane in range(width):
            for q in range(nd):
                out[a + lane, q] = Y[q, lane]
    return out


@njit(nogil=True)
def _scalar_run(n, y0, g, model, model_lin, periods, mode):
    nd = 4 * n
    d1 = model[K.P_D1]
    d2 = model[K.P_D2]
    ws = np.empty((K.N_WS, nd))
    cw = np.empty((3, K.n_coefficients(n)))
    out = np.empty_like(y0)
    regime = np.empty(2 * n, dtype=np.int64)
    for c in range(y0.shape[0]):
        y = y0[c].copy()
        for i in range(n):
            regime[i] = 1 if y[i] >= d1 else (-1 if y[i] <= -d1 else 0)
            regime[n + i] = 1 if y[2 * n + i] >= d2 else (-1 if y[2 * n + i] <= -d2 else 0)
        _scalar_parts(n, y, regime, g, model, model_lin, periods, mode, ws, cw)
        out[c] = y
    return out


@njit(nogil=True)
def _count_redos(n, w, Y, R, g, model, model_lin, periods, lw, fs, fr, sums, crossed, y1, r1, ws, cw, keep_y, keep_r,
                 keep_s, per_step):
    """K.lockstep_period's logic with counters: redone lanes, steps with >= 1 redo, and the
    first keep_y.shape[0] redone (state, regimes, step) kept for the redo microbench."""
    grid_tau0 = g[0]
    grid_dtau = g[1]
    table = g[4]
    nd = 4 * n
    T = model[K.P_T]
    d1 = model[K.P_D1]
    d2 = model[K.P_D2]
    ynew = lw[5]
    no_tan = np.empty((0, nd))
    no_stats = np.empty(0)
    no_sec = np.empty((0, 4))
    no_dense = np.empty((0, nd + 1))
    redos = 0
    steps_with = 0
    kept = 0
    for _ in range(periods):
        for s in range(grid_tau0.shape[0]):
            h = grid_dtau[s] * T
            K.rk4_lanes(n, w, Y, h, table[s, 0], table[s, 1], table[s, 2], R, model, lw, fs, fr, sums)
            k = 0
            for lane in range(w):
                c = False
                for i in range(n):
                    r, _ = _violation(ynew[i, lane], R[i, lane], d1)
                    r2, _ = _violation(ynew[2 * n + i, lane], R[n + i, lane], d2)
                    if r != R[i, lane] or r2 != R[n + i, lane]:
                        c = True
                crossed[lane] = 1 if c else 0
                k += crossed[lane]
            per_step[min(k, per_step.shape[0] - 1)] += 1
            if k > 0:
                steps_with += 1
            for lane in range(w):
                if crossed[lane] == 0:
                    for q in range(nd):
                        Y[q, lane] = ynew[q, lane]
                    continue
                redos += 1
                for q in range(nd):
                    y1[q] = Y[q, lane]
                for m in range(2 * n):
                    r1[m] = R[m, lane]
                if kept < keep_y.shape[0]:
                    keep_y[kept] = y1
                    keep_r[kept] = r1
                    keep_s[kept] = s
                    kept += 1
                _advance_step(n, y1, r1, s, g, model, model_lin, T, True, ws, cw, no_tan, no_tan, False, no_stats,
                              no_sec, 0, no_dense, 0, 0.0)
                for q in range(nd):
                    Y[q, lane] = y1[q]
                for m in range(2 * n):
                    R[m, lane] = r1[m]
    return redos, steps_with, kept


@njit(nogil=True)
def _scalar_parts(n, y, regime, g, model, model_lin, periods, mode, ws, cw):
    """The scalar period: mode 0 the RK4 steps only, 1 + the regime check (no redo), 2 the
    kernel's _advance_period (returns the crossing steps in mode 1 / 2 via a count)."""
    grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs, offsets = g
    nd = 4 * n
    T = model[K.P_T]
    d1 = model[K.P_D1]
    d2 = model[K.P_D2]
    ynew = ws[5]
    no_tan = np.empty((0, nd))
    hits = 0
    if mode == 2:
        for j in range(periods):
            _advance_period(n, y, regime, g, model, model_lin, True, ws, cw, no_tan, no_tan, False, np.empty(0),
                            np.empty((0, 4)), j, np.empty((0, nd + 1)), 0, 0.0)
        return 0
    for _ in range(periods):
        for s in range(grid_tau0.shape[0]):
            h = grid_dtau[s] * T
            _rk4(n, y, h, table[s, 0], table[s, 1], table[s, 2], regime, model, ws[0], ws[1], ws[2], ws[3], ws[4],
                 ws[6], ws[7], ynew)
            if mode == 1:
                crossed = False
                for i in range(n):
                    r, _ = _violation(ynew[i], regime[i], d1)
                    r2, _ = _violation(ynew[2 * n + i], regime[n + i], d2)
                    if r != regime[i] or r2 != regime[n + i]:
                        crossed = True
                if crossed:
                    hits += 1
            for q in range(nd):
                y[q] = ynew[q]
    return hits


@njit(nogil=True)
def _redo_micro(n, keep_y, keep_r, keep_s, count, g, model, model_lin, what, ws, cw):
    """On the kept redo pairs: what 0 the scalar redo (_advance_step), 1 one RK4 step with
    the table's coefficients, 2 one coefficients_at, 3 that RK4 step and the lockstep redo, 4 the
    interleaved coefficients."""
    table = g[4]
    T = model[K.P_T]
    nd = 4 * n
    y = np.empty(nd)
    r = np.empty(2 * n, dtype=np.int64)
    no_tan = np.empty((0, nd))
    ynew = np.empty(nd)
    cross_to = np.empty(2 * n, dtype=np.int64)
    acc = 0.0
    for j in range(count):
        y[:] = keep_y[j]
        r[:] = keep_r[j]
        s = keep_s[j]
        if what == 0:
            _advance_step(n, y, r, s, g, model, model_lin, T, True, ws, cw, no_tan, no_tan, False, np.empty(0),
                          np.empty((0, 4)), 0, np.empty((0, nd + 1)), 0, 0.0)
        elif what == 1:
            _rk4(n, y, g[1][s] * T, table[s, 0], table[s, 1], table[s, 2], r, model, ws[0], ws[1], ws[2], ws[3],
                 ws[4], ws[6], ws[7], ws[5])
        elif what == 2:
            coefficients_at(n, g[0][s] + 0.3 * g[1][s], g[2][s], g[3][s], g[5], g[6], g[7], model, cw[0])
            y[0] = cw[0, 0]
        elif what == 4:
            _coefficients_interleaved(n, g[0][s] + 0.3 * g[1][s], g[2][s], g[3][s], g[5], g[6], g[7], model, cw[0])
            y[0] = cw[0, 0]
        else:  # the lockstep redo from the step's end state (that RK4 step included here)
            _rk4(n, y, g[1][s] * T, table[s, 0], table[s, 1], table[s, 2], r, model, ws[0], ws[1], ws[2], ws[3],
                 ws[4], ws[6], ws[7], ynew)
            _redo_lane(n, y, ynew, r, s, g, model, T, ws, cw, cross_to)
        acc += y[0]
    return acc


@njit(nogil=True)
def _redos_agree(n, keep_y, keep_r, keep_s, count, g, model, model_lin, ws, cw):
    """How many kept pairs the lockstep redo ends exactly where the scalar _advance_step does
    (state and regimes, bit for bit)."""
    table = g[4]
    T = model[K.P_T]
    nd = 4 * n
    no_tan = np.empty((0, nd))
    ynew = np.empty(nd)
    cross_to = np.empty(2 * n, dtype=np.int64)
    same = 0
    for j in range(count):
        y = keep_y[j].copy()
        r = keep_r[j].copy()
        s = keep_s[j]
        _advance_step(n, y, r, s, g, model, model_lin, T, True, ws, cw, no_tan, no_tan, False, np.empty(0),
                      np.empty((0, 4)), 0, np.empty((0, nd + 1)), 0, 0.0)
        y2 = keep_y[j].copy()
        r2 = keep_r[j].copy()
        _rk4(n, y2, g[1][s] * T, table[s, 0], table[s, 1], table[s, 2], r2, model, ws[0], ws[1], ws[2], ws[3],
             ws[4], ws[6], ws[7], ynew)
        _redo_lane(n, y2, ynew, r2, s, g, model, T, ws, cw, cross_to)
        ok = True
        for q in range(nd):
            if y[q] != y2[q]:
                ok = False
        for m in range(2 * n):
            if r[m] != r2[m]:
                ok = False
        same += 1 if ok else 0
    return same


def best_of(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--lanes", type=int, default=16)
    parser.add_argument("--periods", type=int, default=100)
    parser.add_argument("--cells", type=int, default=64)
    parser.add_argument("--workload", default="table1", choices=sorted(WORKLOADS))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    p = WORKLOADS[args.workload]
    prep = prepare(p, Integration())
    n = p.n_planets
    nd = 4 * n
    g = prep.g
    n_steps = len(prep.grid.tau0)
    side = int(round(np.sqrt(args.cells)))
    xs, vs = np.meshgrid(np.linspace(-3, 3, side), np.linspace(-3, 3, side), indexing="ij")
    y0 = pgtcore.initial_states(p, xs.ravel(), vs.ravel())
    cells = len(y0)
    w = args.lanes
    P = args.periods
    d = np.array([prep.model[K.P_D1]] * n + [prep.model[K.P_D2]] * n)[:, None]

    def regimes(Y: np.ndarray) -> np.ndarray:
        x = np.concatenate([Y[:n], Y[2 * n:3 * n]])
        return np.where(x >= d, 1, np.where(x <= -d, -1, 0)).astype(np.int64)

    def lane_ws(width: int) -> tuple:
        return (np.empty((6, nd, width)), np.empty((n, width)), np.empty((n, width)), np.empty((3, width)),
                np.zeros(width, dtype=np.int64))

    groups = [np.ascontiguousarray(y0[a:a + w].T) for a in range(0, cells, w)]
    y1, r1 = np.empty(nd), np.empty(2 * n, dtype=np.int64)  # noqa: F841
    ws, cw = np.empty((K.N_WS, nd)), np.empty((3, K.n_coefficients(n)))

    def run_lanes(mode: int) -> np.ndarray:
        return _lanes_run(n, y0, w, g, prep.model, prep.model_lin, P, mode)

    def run_scalar(mode: int) -> np.ndarray:
        return _scalar_run(n, y0, g, prep.model, prep.model_lin, P, mode)

    # counts (and a check that the counting copy is the kernel: same end states)
    keep = 4000
    keep_y, keep_r, keep_s = np.empty((keep, nd)), np.empty((keep, 2 * n), dtype=np.int64), np.empty(keep, np.int64)
    per_step = np.zeros(w + 1, dtype=np.int64)
    redos = steps_with = kept = 0
    for Y0 in groups:
        Y, R = Y0.copy(), regimes(Y0)
        lw, fs, fr, sums, crossed = lane_ws(Y.shape[1])
        r_, s_, k_ = _count_redos(n, Y.shape[1], Y, R, g, prep.model, prep.model_lin, P, lw, fs, fr, sums, crossed,
                                  y1, r1, ws, cw, keep_y[kept:], keep_r[kept:], keep_s[kept:], per_step)
        redos, steps_with, kept = redos + r_, steps_with + s_, kept + k_
    ends = {m: run_lanes(m) for m in (2, 3)}
    ends["scalar"] = run_scalar(2)
    faithful = bool(np.array_equal(ends[2], ends[3]) and np.array_equal(ends[2], ends["scalar"]))
    for m in (0, 1, 2, 3, 4):  # compile
        _redo_micro(n, keep_y, keep_r, keep_s, 1, g, prep.model, prep.model_lin, m, ws, cw)
    saved = (P,)
    P = 2
    for m in (0, 1, 2, 3):
        run_lanes(m)
        if m < 3:
            run_scalar(m)
    (P,) = saved

    t_lanes = {m: np.inf for m in (0, 1, 2, 3)}
    t_scalar = {m: np.inf for m in (0, 1, 2)}
    micro = {m: np.inf for m in (0, 1, 2, 3, 4)}
    for _ in range(args.repeat):  # interleaved: the machine's load hits every part alike
        for m in (0, 1, 2, 3):
            t_lanes[m] = min(t_lanes[m], best_of(lambda: run_lanes(m), 1))
            if m < 3:
                t_scalar[m] = min(t_scalar[m], best_of(lambda: run_scalar(m), 1))
        for m in (0, 1, 2, 3, 4):
            micro[m] = min(micro[m], best_of(
                lambda: _redo_micro(n, keep_y, keep_r, keep_s, kept, g, prep.model, prep.model_lin, m, ws, cw), 1))
    cell_steps = cells * P * n_steps
    ns = 1e9 / cell_steps
    print(f"workload {args.workload}: {cells} cells x {P} periods x {n_steps} steps/period, lanes {w}; "
          f"end states: kernel == previous kernel == scalar, bit for bit: {faithful}")
    print(f"redone lanes: {redos} ({redos / (cells * P):.2f} per cell and period, {redos / (cells * P * n_steps):.4f} "
          f"per lane-step); steps with >= 1 redo: {steps_with / (len(groups) * P * n_steps):.1%} of group steps")
    print("   redone lanes per group step: " + ", ".join(f"{k}: {v / per_step.sum():.3f}"
                                                     for k, v in enumerate(per_step) if v))
    agree = _redos_agree(n, keep_y, keep_r, keep_s, kept, g, prep.model, prep.model_lin, ws, cw)
    print(f"lockstep redo == scalar redo (state and regimes, bit for bit): {agree} of {kept} kept redos")
    redo_ns = micro[0] / kept * 1e9
    rk4_ns = micro[1] / kept * 1e9
    coef_ns = micro[2] / kept * 1e9
    print(f"one redo (_advance_step, {kept} kept pairs): {redo_ns:7.0f} ns = {redo_ns / rk4_ns:5.1f} scalar RK4 steps "
          f"({rk4_ns:.0f} ns); one coefficients_at {coef_ns:.0f} ns = {coef_ns / rk4_ns:.2f} steps")
    inter_ns = micro[4] / kept * 1e9
    print(f"one coefficients_at with the series interleaved (lockstep's): {inter_ns:.0f} ns = "
          f"{inter_ns / rk4_ns:.2f} steps")
    new_ns = micro[3] / kept * 1e9 - rk4_ns
    print(f"the lockstep redo (_redo_lane, from the vector step's end state): {new_ns:7.0f} ns = "
          f"{new_ns / rk4_ns:5.1f} scalar RK4 steps")
    previous = {0: t_lanes[0], 1: t_lanes[1], 2: t_lanes[3]}
    for label, t in (("lockstep", t_lanes), ("previous", previous), ("scalar", t_scalar)):
        vec, chk, full = t[0], t[1] - t[0], t[2] - t[1]
        tot = t[2]
        print(f"{label:9s}: {tot * ns:6.1f} ns per cell-step = steps {vec * ns:6.1f} ({vec / tot:5.1%}) + check/merge "
              f"{chk * ns:6.1f} ({chk / tot:5.1%}) + redos {full * ns:6.1f} ({full / tot:5.1%})")
    print(f"scalar / lockstep time (period loop only): {t_scalar[2] / t_lanes[2]:.2f}x (previous lockstep "
          f"{t_scalar[2] / t_lanes[3]:.2f}x); vector steps alone {t_scalar[0] / t_lanes[0]:.2f}x; redos by count x "
          f"the timed redo: {redos * redo_ns / 1e9 / t_lanes[3]:.1%} of the previous lockstep loop, "
          f"{redos * new_ns / 1e9 / t_lanes[2]:.1%} of the new")

    # the cell stages: evaluate minus the period loop, same cells and periods
    kw = dict(method="fixed", n_transient=P, n_record=2)
    pgtcore.evaluate(p, y0[:2], parallel=False, kernel="lockstep", lanes=w, **dict(kw, n_transient=2))
    pgtcore.evaluate(p, y0[:2], parallel=False, kernel="scalar", share_orbits=False, **dict(kw, n_transient=2))
    t_ev_l = best_of(lambda: pgtcore.evaluate(p, y0, parallel=False, kernel="lockstep", lanes=w, **kw), args.repeat)
    t_ev_s = best_of(lambda: pgtcore.evaluate(p, y0, parallel=False, kernel="scalar", share_orbits=False, **kw),
                     args.repeat)
    print(f"evaluate (fixed, {P} transient + 2 recorded periods): lockstep {t_ev_l:.3f} s, scalar {t_ev_s:.3f} s "
          f"({t_ev_s / t_ev_l:.2f}x); outside the period loop: lockstep {1 - t_lanes[2] / t_ev_l:.1%}, "
          f"scalar {1 - t_scalar[2] / t_ev_s:.1%}")


if __name__ == "__main__":
    main()
