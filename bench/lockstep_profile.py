"""Where the lockstep period's time goes, against the scalar period, on the same cells
(default: Table 1, omega 2.7, eps 0.02, contact loss). Every number measured in this run.

The parts are timed by subtraction of loops that run the same periods on the same lanes:
  rk4     : the vector RK4 steps only (state advanced, no regime check)
  + mask  : and the regime check of every lane after every step (no redo)
  period  : the kernel's lockstep_period (crossing lanes redone by _redo_lane)
  scalar  : the scalar _advance_period, cell after cell
and a counting copy of the period gives the redone lane steps.
The end states of the lockstep and the scalar periods are compared bit for bit.

Run: .venv/bin/python bench/lockstep_profile.py [--lanes 32] [--periods 100] [--workload table1|sect42]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from numba import literally, njit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import pgtcore  # noqa: E402
from pgtcore._kernel import lockstep as L  # noqa: E402
from pgtcore._kernel.cache import LiteralEntry  # noqa: E402
from pgtcore._kernel.layout import N_WS, P_D1, P_D2, P_T, n_coefficients  # noqa: E402
from pgtcore._kernel.step import _advance_period  # noqa: E402
from pgtcore.integration import LANE_WIDTHS, Integration, prepare  # noqa: E402

WORKLOADS = {"table1": pgtcore.Params(omega=2.7, eps1=0.02, eps2=0.02),
             "sect42": pgtcore.Params(omega=4.4, eps1=0.14, eps2=0.14, F1=0.1, F2=0.1)}


def lanes_parts(width: int):
    """The timed loops at a compile-time width (as the kernel compiles it)."""

    @njit
    def parts(n, B, g, model, count, mode):
        literally(n)
        W = width
        grid_tau0, grid_dtau, table = g[0], g[1], g[4]
        T = model[P_T]
        d1 = model[P_D1]
        d2 = model[P_D2]
        yr, _, _, _, _, _, new, _, _, _, rr, fl, _ = L.lane_rows(n)
        nd = 4 * n
        y1, y2 = np.empty(nd), np.empty(nd)
        r1, cross_to = np.empty(2 * n, dtype=np.int64), np.empty(2 * n, dtype=np.int64)
        ws, cw = np.empty((N_WS, nd)), np.empty((3, n_coefficients(n)))
        crossings = 0
        for _ in range(count):
            if mode == 2:
                L.lockstep_period(n, W, W, B, g, model, y1, y2, r1, ws, cw, cross_to)
                continue
            for s in range(grid_tau0.shape[0]):
                L.rk4_lanes(n, W, B, grid_dtau[s] * T, table[s, 0], table[s, 1], table[s, 2], model, r1, False)
                if mode == 1 or mode == 3:
                    for lane in range(W):
                        B[fl * W + lane] = 0.0
                    for i in range(n):
                        for lane in range(W):
                            x = B[(new + i) * W + lane]
                            r = B[(rr + i) * W + lane]
                            out_s = (((r == 1.0) & (x < d1)) | ((r == -1.0) & (x > -d1))
                                     | ((r == 0.0) & ((x > d1) | (x < -d1))))
                            x = B[(new + 2 * n + i) * W + lane]
                            r = B[(rr + n + i) * W + lane]
                            out_r = (((r == 1.0) & (x < d2)) | ((r == -1.0) & (x > -d2))
                                     | ((r == 0.0) & ((x > d2) | (x < -d2))))
                            B[fl * W + lane] = 1.0 if (out_s | out_r) else B[fl * W + lane]
                    for lane in range(W):
                        if mode == 3 and B[fl * W + lane] != 0.0:  # the kernel's redo, counted
                            crossings += 1
                            for q in range(nd):
                                y1[q] = B[(yr + q) * W + lane]
                                y2[q] = B[(new + q) * W + lane]
                            for m in range(2 * n):
                                r1[m] = int(B[(rr + m) * W + lane])
                            L._redo_lane(n, y1, y2, r1, s, g, model, T, ws, cw, cross_to)
                            for q in range(nd):
                                B[(new + q) * W + lane] = y1[q]
                            for m in range(2 * n):
                                B[(rr + m) * W + lane] = float(r1[m])
                for j in range(nd * W):
                    B[yr * W + j] = B[new * W + j]
        return crossings

    return LiteralEntry(parts)


@njit
def _scalar_periods(n, Y, R, g, model, model_lin, count):
    literally(n)
    nd = 4 * n
    ws, cw = np.empty((N_WS, nd)), np.empty((3, n_coefficients(n)))
    no_tan = np.empty((0, nd))
    y, r = np.empty(nd), np.empty(2 * n, dtype=np.int64)
    for lane in range(Y.shape[1]):
        y[:] = Y[:, lane]
        r[:] = R[:, lane]
        for j in range(count):
            _advance_period(n, y, r, g, model, model_lin, True, ws, cw, no_tan, no_tan, False, np.empty(0),
                            np.empty((0, 4)), j, np.empty((0, nd + 1)), 0, 0.0)
        Y[:, lane] = y
        R[:, lane] = r


scalar_periods = LiteralEntry(_scalar_periods)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--lanes", type=int, default=32, choices=LANE_WIDTHS)
    parser.add_argument("--periods", type=int, default=100)
    parser.add_argument("--warm", type=int, default=20, help="periods run first, not timed (past the start)")
    parser.add_argument("--workload", default="table1", choices=sorted(WORKLOADS))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    p = WORKLOADS[args.workload]
    prep = prepare(p, Integration())
    n, W, P = p.n_planets, args.lanes, args.periods
    nd = 4 * n
    spp = len(prep.grid.tau0)
    xs, vs = np.meshgrid(np.linspace(-3, 3, 4), np.linspace(-3, 3, W // 4), indexing="ij")
    y0 = pgtcore.initial_states(p, xs.ravel(), vs.ravel())
    rows = L.lane_rows.py_func(n)
    d = np.array([prep.model[P_D1]] * n + [prep.model[P_D2]] * n)[:, None]

    def buffer(Y: np.ndarray) -> np.ndarray:
        x = np.concatenate([Y[:n], Y[2 * n:3 * n]])
        B = np.zeros(rows[-1] * W)
        B[:nd * W] = Y.ravel()
        B[rows[10] * W:(rows[10] + 2 * n) * W] = np.where(x >= d, 1.0, np.where(x <= -d, -1.0, 0.0)).ravel()
        return B

    parts = lanes_parts(W)
    t = time.perf_counter()
    start = buffer(np.ascontiguousarray(y0.T))
    parts(n, start, prep.g, prep.model, max(args.warm, 1), 2)  # compile, and past the initial values
    for mode in (0, 1):
        parts(n, start.copy(), prep.g, prep.model, 1, mode)
    redos = parts(n, start.copy(), prep.g, prep.model, P, 3)
    R0 = start[rows[10] * W:(rows[10] + 2 * n) * W].reshape(2 * n, W).astype(np.int64)
    Y0 = start[:nd * W].reshape(nd, W).copy()
    scalar_periods(n, Y0.copy(), R0.copy(), prep.g, prep.model, prep.model_lin, 1)
    print(f"compile and {args.warm} warm-up periods: {time.perf_counter() - t:.1f} s")
    best: dict[str, float] = {}
    ends = {}
    for _ in range(args.repeat):  # interleaved: the machine's load hits every part alike
        for part in ("rk4", "+ mask", "period", "scalar"):
            B = start.copy()
            Y, R = Y0.copy(), R0.copy()
            t = time.perf_counter()
            if part == "scalar":
                scalar_periods(n, Y, R, prep.g, prep.model, prep.model_lin, P)
            else:
                parts(n, B, prep.g, prep.model, P, {"rk4": 0, "+ mask": 1, "period": 2}[part])
            best[part] = min(best.get(part, np.inf), time.perf_counter() - t)
            ends[part] = Y if part == "scalar" else B[:nd * W].reshape(nd, W)
    steps = W * P * spp
    same = np.array_equal(ends["period"], ends["scalar"])
    print(f"{args.workload}: {W} lanes, {P} periods of {spp} steps after {args.warm}; lockstep end states equal "
          f"the scalar ones bit for bit: {same}")
    print(f"redone lane steps (a regime left): {redos / (W * P):.2f} per lane and period")
    for part in ("rk4", "+ mask", "period", "scalar"):
        ns = best[part] / steps * 1e9
        print(f"   {part:7s}: {steps / best[part]:10.3e} lane-steps/s  {ns:6.1f} ns/lane-step  "
              f"{best['scalar'] / best[part]:5.2f}x scalar")
    redo = best["period"] - best["+ mask"]
    print(f"   mask  : {(best['+ mask'] - best['rk4']) / steps * 1e9:5.1f} ns/lane-step; redo and what surrounds it: "
          f"{redo / steps * 1e9:5.1f} ns/lane-step = {redo / max(redos, 1) * 1e6:.2f} us per redone lane step")


if __name__ == "__main__":
    main()
