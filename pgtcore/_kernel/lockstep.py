"""Cells in SIMD lockstep: a group of W cells of one block advanced together, one grid step
at a time, in structure-of-arrays layout, so that the lane loop is innermost and LLVM turns
it into vector instructions.

The group's arrays live in one flat buffer of rows of W doubles (`lane_rows`: the state,
the RK4 stages, the mesh forces, the regimes as -1.0 / 0.0 / 1.0, the crossing flags), and
the planet count n and the width W are compile-time constants (`literally`): every index is
then a constant offset from one base pointer, LLVM can prove that no store aliases another
row's load, and the fixed-count lane loops unroll into packed instructions without runtime
alias checks or remainder loops (the evidence: docs/kernel.md; W is `WIDTH`).

All cells of a block share one parameter set, hence one step grid and one coefficient
table: only states and contact regimes differ between lanes. The regime logic of `_rhs` is
a select per lane (both contact branches computed, one kept), so a lane's arithmetic is
exactly the scalar kernel's, operation for operation (no fastmath, no FMA contraction): a
lane's state after a step is bit-identical to the scalar step's.

A lane whose step leaves its regime (a mesh crosses x = +-D) is redone on its own from the
step's start (`_redo_lane`: events located, regimes switched, as the scalar `_advance_step`);
the other lanes keep their vector step. Between periods each lane's cell runs its own scalar
stages (checks, Newton, probes, records: cell.cell_after); a lane whose cell is done takes the
next cell of the block, and once none is left the group narrows (the last lane moves into
the freed slot). The lanes past the live ones are computed and ignored (a vector instruction
costs the same for fewer lanes); once a third of the width or less is live, the rest of the
cells run one at a time through the scalar period, which is the same arithmetic.

Cells are independent here: no stable orbit found by one cell is offered to another (the
serial scalar path's `share_orbits`), which is what lets lanes finish in any order. With
orbit sharing off the scalar kernel gives bit for bit the same results."""

from __future__ import annotations

import math

import numpy as np
from numba import literally

from .cache import kernel
from .cell import cell_after, cell_begin, cell_scratch
from .layout import (C_COS, C_H2S, C_HPR, C_HPS, C_HR, C_HS, C_KR, C_KS, I_N_MAX, L_K, L_WORK, MAX_EVENTS_PER_STEP,
                     N_LANE_FLOAT, N_LANE_INT, N_WS, P_BOUND, P_D1, P_D2, P_MUR, P_MUS, P_T, W_CROSS, W_FR, W_FS,
                     W_K1, W_K2, W_K3, W_K4, W_TMP, n_coefficients)
from .linalg import _bounded
from .events import _earliest_crossing, _regimes_from_state
from .rhs import _copy_in_phase, _rk4, lane_rows, rk4_lanes
from .step import _advance_period

# the vector width compiled (cells in flight per group). bench/kernel.py section 4 measured 8
# and 16 slower than 32 on AVX-512 and AVX2 hosts, and each width costs ~1 min of compiling
WIDTH = 32
WIDTHS = (WIDTH,)  # the kernels below write it as the literal 32: literally() needs a literal
# the group runs the vector period while more than 1 / LIVE_SHARE of its lanes are live, and
# its cells one by one through the scalar period after (the same arithmetic)
LIVE_SHARE = 3


def runs_in_lanes(cells: int, lanes: int) -> bool:
    """Whether a call of `cells` cells on `lanes` lanes ever runs the vector period; if not,
    the scalar kernel without orbit sharing gives the same results without compiling this
    module's kernels."""
    return LIVE_SHARE * cells > lanes


@kernel(inline="always")
def _coefficients_interleaved(n, tau, piece, wrap, breaks, coeffs, offsets, model, out):
    """`coefficients_at`, its Chebyshev series of one mesh summed in one loop: the same
    operations per series (the same bits), the recurrences side by side instead of one
    latency-bound chain after another."""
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
        u2 = 2.0 * u
        cc = coeffs[t, j]
        a0 = a1 = b0 = b1 = c0 = c1 = e0 = e1 = 0.0
        for k in range(cc.shape[1] - 1, 0, -1):
            a0, a1 = cc[0, k] + u2 * a0 - a1, a0
            b0, b1 = cc[1, k] + u2 * b0 - b1, b0
            c0, c1 = cc[2, k] + u2 * c0 - c1, c0
            e0, e1 = cc[3, k] + u2 * e0 - e1, e0
        if t == 0:
            out[C_KS * n + m] = cc[0, 0] + u * a0 - a1
            out[C_HS * n + m] = 1.0 + mus * (cc[1, 0] + u * b0 - b1)
            out[C_HPS * n + m] = 1.0 + mus * (cc[2, 0] + u * c0 - c1)
            out[C_H2S * n + m] = 1.0 + mus * (cc[3, 0] + u * e0 - e1)
        else:
            i = m - n
            out[C_KR * n + i] = cc[0, 0] + u * a0 - a1
            out[C_HR * n + i] = 1.0 + mur * (cc[1, 0] + u * b0 - b1)
            out[C_HPR * n + i] = 1.0 + mur * (cc[2, 0] + u * c0 - c1)
    out[C_COS * n] = math.cos(2.0 * math.pi * tau)


@kernel
def _redo_lane(n, y, ynew, regime, s, g, model, T, ws, cl, cross_to):
    """The scalar `_advance_step` (event location on; no tangents, recording or dense
    output) of a lane whose vector step y -> ynew over grid step s left its regime, without
    the work that step already holds: the first RK4 step is the vector step itself, the
    coefficients at the grid times come from the table, and those at a located event from
    the partial step that reached it. The same operations on the same numbers as the scalar
    step, so the same state and regimes bit for bit (the scalar step evaluates the
    coefficients at the start, middle and end of every substep afresh: six evaluations per
    event here cut to three)."""
    grid_tau0, grid_dtau, grid_piece, grid_wrap, table, breaks, coeffs, offsets = g
    nd = 4 * n
    d1 = model[P_D1]
    d2 = model[P_D2]
    cross_th = ws[W_CROSS]
    tau_a = grid_tau0[s]
    tau_b = tau_a + grid_dtau[s]
    piece = grid_piece[s]
    wrap = grid_wrap[s]
    ca = table[s, 0]
    cb = table[s, 2]
    e_row = 1
    events = 0
    first = True
    while True:
        h = (tau_b - tau_a) * T
        if not first:
            if tau_a == grid_tau0[s]:
                cmid = table[s, 1]
            else:
                _coefficients_interleaved(n, 0.5 * (tau_a + tau_b), piece, wrap, breaks, coeffs, offsets, model, cl[0])
                cmid = cl[0]
            _rk4(n, y, h, ca, cmid, cb, regime, model, ws[W_K1], ws[W_K2], ws[W_K3], ws[W_K4], ws[W_TMP], ws[W_FS],
                 ws[W_FR], ynew)
        first = False
        th_min, m_min = _earliest_crossing(n, y, ynew, regime, h, d1, d2, cross_th, cross_to)
        if m_min < 0 or events >= MAX_EVENTS_PER_STEP:
            for q in range(nd):
                y[q] = ynew[q]
            if m_min >= 0:  # event budget spent (chattering): resynchronise regimes
                _regimes_from_state(n, y, model, regime)
            return
        events += 1
        if th_min * h > 1e-13 * T:  # the event moved the time on
            if th_min < 1.0:
                tau_e = tau_a + th_min * (tau_b - tau_a)
                h_e = (tau_e - tau_a) * T
                _coefficients_interleaved(n, 0.5 * (tau_a + tau_e), piece, wrap, breaks, coeffs, offsets, model, cl[0])
                _coefficients_interleaved(n, tau_e, piece, wrap, breaks, coeffs, offsets, model, cl[e_row])
                _rk4(n, y, h_e, ca, cl[0], cl[e_row], regime, model, ws[W_K1], ws[W_K2], ws[W_K3], ws[W_K4],
                     ws[W_TMP], ws[W_FS], ws[W_FR], ynew)
                ca = cl[e_row]
                e_row = 3 - e_row
            else:
                tau_e = tau_b
                ca = cb
            for q in range(nd):
                y[q] = ynew[q]
            tau_a = tau_e
        # meshes crossing at the same instant switch together (as in `_advance_step`)
        for m in range(2 * n):
            if cross_th[m] <= th_min + 1e-12:
                regime[m] = cross_to[m]
        if tau_b - tau_a <= 1e-15:
            return


@kernel
def lockstep_period(n, W, w, B, g, model, y1, y2, r1, ws, cw, cross_to):
    """One excitation period of the W lanes of B (event location on): every grid step in
    lockstep; a live lane (0..w-1) whose step leaves its regime is redone alone from that
    step (`_redo_lane`)."""
    literally(n)
    literally(W)
    yr, _, _, _, _, _, new, _, _, _, rr, fl, _ = lane_rows(n)
    grid_tau0 = g[0]
    grid_dtau = g[1]
    table = g[4]
    nd = 4 * n
    T = model[P_T]
    d1 = model[P_D1]
    d2 = model[P_D2]
    for s in range(grid_tau0.shape[0]):
        h = grid_dtau[s] * T
        rk4_lanes(n, W, B, h, table[s, 0], table[s, 1], table[s, 2], model, r1, False)
        # `_violation` as a mask, without branches: a mesh's new position outside its regime
        for lane in range(W):
            B[fl * W + lane] = 0.0
        for i in range(n):
            for lane in range(W):
                x = B[(new + i) * W + lane]
                r = B[(rr + i) * W + lane]
                out_s = ((r == 1.0) & (x < d1)) | ((r == -1.0) & (x > -d1)) | ((r == 0.0) & ((x > d1) | (x < -d1)))
                x = B[(new + 2 * n + i) * W + lane]
                r = B[(rr + n + i) * W + lane]
                out_r = ((r == 1.0) & (x < d2)) | ((r == -1.0) & (x > -d2)) | ((r == 0.0) & ((x > d2) | (x < -d2)))
                B[fl * W + lane] = 1.0 if (out_s | out_r) else B[fl * W + lane]
        for lane in range(w):
            if B[fl * W + lane] == 0.0:
                continue
            for q in range(nd):
                y1[q] = B[(yr + q) * W + lane]
                y2[q] = B[(new + q) * W + lane]
            for m in range(2 * n):
                r1[m] = int(B[(rr + m) * W + lane])
            _redo_lane(n, y1, y2, r1, s, g, model, T, ws, cw, cross_to)
            for q in range(nd):
                B[(new + q) * W + lane] = y1[q]
            for m in range(2 * n):
                B[(rr + m) * W + lane] = float(r1[m])
        for j in range(nd * W):
            B[yr * W + j] = B[new * W + j]


@kernel(inline="always")
def _lane_to(n, W, B, lane, y, regime):
    yr, _, _, _, _, _, _, _, _, _, rr, _, _ = lane_rows(n)
    for q in range(4 * n):
        y[q] = B[(yr + q) * W + lane]
    for m in range(2 * n):
        regime[m] = int(B[(rr + m) * W + lane])


@kernel(inline="always")
def _lane_from(n, W, B, lane, y, regime):
    yr, _, _, _, _, _, _, _, _, _, rr, _, _ = lane_rows(n)
    for q in range(4 * n):
        B[(yr + q) * W + lane] = y[q]
    for m in range(2 * n):
        B[(rr + m) * W + lane] = float(regime[m])


@kernel
def _move_lane(n, W, src, dst, B, hists, lane_int, lane_float, cell_of, y, regime):
    """Lane src into slot dst; src is left at rest and separated (a dead lane's arithmetic
    stays finite)."""
    _lane_to(n, W, B, src, y, regime)
    _lane_from(n, W, B, dst, y, regime)
    for q in range(4 * n):
        y[q] = 0.0
    for m in range(2 * n):
        regime[m] = 0
    _lane_from(n, W, B, src, y, regime)
    hists[dst] = hists[src]
    lane_int[dst] = lane_int[src]
    lane_float[dst] = lane_float[src]
    cell_of[dst] = cell_of[src]


@kernel
def _lockstep_cells(n, W, y0, first, cells, icfg, fcfg, basis, g, model, model_lin, poincare, stats, sec, mult,
                    final, info):
    """Cells first..cells-1 of y0 (rows), W at a time in lockstep (event location on)."""
    literally(n)
    literally(W)
    nd = 4 * n
    bound = model[P_BOUND]
    B = np.zeros(lane_rows(n)[12] * W)
    hists = np.empty((W, 2 * icfg[I_N_MAX] + 2, nd))
    lane_int = np.zeros((W, N_LANE_INT), dtype=np.int64)
    lane_float = np.zeros((W, N_LANE_FLOAT))
    cell_of = np.full(W, -1, dtype=np.int64)
    y1 = np.empty(nd)
    y2 = np.empty(nd)
    r1 = np.empty(2 * n, dtype=np.int64)
    cross_to = np.empty(2 * n, dtype=np.int64)
    ws = np.empty((N_WS, nd))
    cw = np.empty((3, n_coefficients(n)))
    no_tan = np.empty((0, nd))
    tmp = cell_scratch(n, icfg, basis.shape[0])
    known_pts = np.empty((0, 1, nd))
    known_p = np.zeros(0, dtype=np.int64)
    known_n = np.zeros(1, dtype=np.int64)
    w = 0
    next_cell = first
    # fill the lanes; a cell done at once (fixed method without transient) takes none
    while w < W and next_cell < cells:
        c = next_cell
        next_cell += 1
        if not cell_begin(n, y0[c], y1, r1, icfg, fcfg, basis, g, model, model_lin, ws, cw, poincare[c], stats[c],
                          sec[c], mult[c], final[c], info[c], lane_int[w], lane_float[w], tmp):
            _lane_from(n, W, B, w, y1, r1)
            cell_of[w] = c
            w += 1
    while w > 0:
        for lane in range(w):
            lane_int[lane, L_K] += 1
            lane_float[lane, L_WORK] += 1.0
        if LIVE_SHARE * w > W:
            lockstep_period(n, W, w, B, g, model, y1, y2, r1, ws, cw, cross_to)
        else:  # few lanes live: the scalar period, lane by lane (the same arithmetic)
            for lane in range(w):
                _lane_to(n, W, B, lane, y1, r1)
                _advance_period(n, y1, r1, g, model, model_lin, np.bool_(True), ws, cw, no_tan, no_tan, np.bool_(False),
                                np.empty(0), np.empty((0, 4)), np.int64(0), np.empty((0, nd + 1)), np.int64(0), 0.0)
                _lane_from(n, W, B, lane, y1, r1)
        # each lane's own stages; downwards, so that a lane moved into a freed slot is done
        for lane in range(w - 1, -1, -1):
            _lane_to(n, W, B, lane, y1, r1)
            k = lane_int[lane, L_K]
            hist = hists[lane]
            ok = _bounded(y1, bound)
            if ok:
                hist[k % hist.shape[0]] = y1
            c = cell_of[lane]
            done = cell_after(ok, n, y1, r1, icfg, fcfg, basis, g, model, model_lin, known_pts, known_p, known_n, ws,
                              cw, hist, poincare[c], stats[c], sec[c], mult[c], final[c], info[c], lane_int[lane],
                              lane_float[lane], tmp)
            while done and next_cell < cells:
                c = next_cell
                next_cell += 1
                done = cell_begin(n, y0[c], y1, r1, icfg, fcfg, basis, g, model, model_lin, ws, cw, poincare[c],
                                  stats[c], sec[c], mult[c], final[c], info[c], lane_int[lane], lane_float[lane], tmp)
                cell_of[lane] = c
            if done:  # no cell left: the last lane takes this slot
                w -= 1
                if lane != w:
                    _move_lane(n, W, w, lane, B, hists, lane_int, lane_float, cell_of, y1, r1)
                continue
            _lane_from(n, W, B, lane, y1, r1)


@kernel
def integrate_lockstep(n, y0, icfg, fcfg, basis, g, model, model_lin, poincare, stats, sec, mult, final, info):
    """The cells of y0 on the calling thread, WIDTH at a time in SIMD
    lockstep (see the module's docstring); results as `integrate_batch_serial` without orbit
    sharing."""
    literally(n)
    _lockstep_cells(n, 32, y0, np.int64(0), y0.shape[0], icfg, fcfg, basis, g, model, model_lin, poincare, stats, sec,
                    mult, final, info)
