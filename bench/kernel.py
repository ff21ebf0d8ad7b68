"""Kernel benchmark, every number measured in this one run on this machine.

1. pgtcore.evaluate against a scipy solve_ivp (DOP853 + events) implementation of the same
   frictionless rectangular-stiffness model, at equal accuracy, on the same cells.
2. Per-step cost of the Numba RK4 step against the same step written in C (-O2).
3. Early-stop speed-up on Table 1 grids of initial values.

Run: make bench   (or .venv/bin/python bench/kernel.py [--quick])
"""

from __future__ import annotations

import argparse
import ctypes
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import pgtcore  # noqa: E402
from pgtcore import Params  # noqa: E402
from pgtcore import _kernel as K  # noqa: E402
from pgtcore.integration import Integration, prepare  # noqa: E402
from test_reference import _rectangular  # noqa: E402  (the independent scipy model)


def timed(fn, *args, **kw):
    t = time.perf_counter()
    out = fn(*args, **kw)
    return out, time.perf_counter() - t


def kernel_vs_scipy(quick: bool) -> None:
    p = Params(stiffness="rectangular", stiffness_ratio=1.6, ring_stiffness_ratio=0.9, mu_s=0.0, mu_r=0.0,
               eps1=0.03, eps2=0.03)
    periods = 4 if quick else 8
    starts = [(1.05, 0.0), (2.0, -1.0), (-0.5, 1.5), (0.3, 0.8)]
    y0 = np.vstack([pgtcore.initial_states(p, [x], [v]) for x, v in starts])
    ref = _rectangular(p)
    truth = np.array([ref.poincare(y, periods, rtol=1e-12, atol=1e-14)[-1] for y in y0])

    spp = 256
    grid_steps = len(prepare(p, Integration(steps_per_period=spp)).grid.tau0)
    pgtcore.evaluate(p, y0[:1], method="fixed", n_transient=1, n_record=2)  # compile / load cache
    r = pgtcore.evaluate(p, y0, method="fixed", n_transient=periods - 2, n_record=2, steps_per_period=spp)
    kernel_err = np.abs(r.poincare[:, -1] - truth).max()
    many = np.repeat(y0, 64, axis=0)
    _, t1 = timed(pgtcore.evaluate, p, many, method="fixed", n_transient=periods - 2, n_record=2,
                  steps_per_period=spp, threads=1)
    _, t2 = timed(pgtcore.evaluate, p, many, method="fixed", n_transient=periods - 2, n_record=2,
                  steps_per_period=spp)
    # the kernel also integrates the Lyapunov tangent over the 2 recorded periods
    kernel_steps = len(many) * (periods + 2) * grid_steps

    chosen = None
    for rtol in (1e-7, 1e-8, 1e-9, 1e-10, 1e-11):
        (est, ), _ = timed(lambda: [np.array([ref.poincare(y, periods, rtol=rtol, atol=rtol * 1e-2)[-1] for y in y0])])
        err = np.abs(est - truth).max()
        if err <= kernel_err:
            chosen = (rtol, err)
            break
    rtol, scipy_err = chosen if chosen else (1e-11, err)
    import reference as refmod

    calls = {"nfev": 0}
    original = refmod.solve_ivp

    def counting(*a, **kw):
        sol = original(*a, **kw)
        calls["nfev"] += sol.nfev
        return sol

    refmod.solve_ivp = counting
    _, ts = timed(lambda: [ref.poincare(y, periods, rtol=rtol, atol=rtol * 1e-2) for y in y0])
    refmod.solve_ivp = original
    scipy_steps = calls["nfev"] / 12  # DOP853: 12 right-hand-side evaluations per step

    k_cell = t1 / len(many)
    s_cell = ts / len(y0)
    print("== 1. kernel vs scipy solve_ivp, same cells, equal accuracy ==")
    print(f"model: rectangular stiffness, mu = 0, eps = 0.03 (separation and back-side contact), {periods} periods")
    print(f"max Poincare error vs DOP853 rtol=1e-12: kernel (RK4, {spp} steps/period) {kernel_err:.1e}, "
          f"scipy (DOP853 rtol={rtol:g}) {scipy_err:.1e}")
    print(f"kernel, 1 thread : {len(many) / t1:10.1f} cells/s  {kernel_steps / t1:12.3e} RK4 steps/s  "
          f"{t1 / kernel_steps * 1e9:6.0f} ns/step")
    print(f"kernel, {os.cpu_count()} threads: {len(many) / t2:10.1f} cells/s  {kernel_steps / t2:12.3e} RK4 steps/s")
    print(f"scipy            : {len(y0) / ts:10.3f} cells/s  {scipy_steps / ts:12.3e} DOP853 steps/s "
          f"({calls['nfev'] / ts:.3e} rhs/s)")
    print(f"ratio per cell (scipy time / kernel time, 1 thread): {s_cell / k_cell:8.0f}x")


def per_step_vs_c() -> None:
    print("\n== 2. per-step cost: Numba kernel vs the same RK4 step in C ==")
    cc = shutil.which("gcc") or shutil.which("cc")
    p = Params(eps1=0.005, eps2=0.005)  # drive-side contact throughout: no events, pure stepping
    prep = prepare(p, Integration())
    n_steps = len(prep.grid.tau0)
    y0 = pgtcore.initial_states(p, [1.05], [0.0])
    periods = 2000
    pgtcore.evaluate(p, y0, method="fixed", n_transient=1, n_record=2, threads=1)
    r, tk = timed(pgtcore.evaluate, p, y0, method="fixed", n_transient=periods - 4, n_record=2, threads=1)
    k_ns = tk / (periods * n_steps) * 1e9
    print(f"kernel (pgtcore.evaluate, incl. event checks, tables, analysis): {k_ns:6.0f} ns/step")
    if cc is None:
        print("no C compiler found: C yardstick skipped")
        return
    with tempfile.TemporaryDirectory() as tmp:
        lib_path = Path(tmp) / "rk4ref.so"
        subprocess.run([cc, "-O2", "-shared", "-fPIC", "-o", str(lib_path), str(ROOT / "bench" / "rk4_reference.c")],
                       check=True)
        lib = ctypes.CDLL(str(lib_path))
        dp = ctypes.POINTER(ctypes.c_double)
        y = y0[0].copy()
        table = np.ascontiguousarray(prep.g[4])
        dt = prep.grid.dtau * prep.model[K.P_T]
        _, tc = timed(lib.run_rk4, p.n_planets, y.ctypes.data_as(dp), table.ctypes.data_as(dp), n_steps,
                      table.shape[2], dt.ctypes.data_as(dp), prep.model.ctypes.data_as(dp), periods)
        c_ns = tc / (periods * n_steps) * 1e9
        print(f"C (gcc -O2, RK4 step only, same table)                        : {c_ns:6.0f} ns/step")
        print(f"kernel / C per step: {k_ns / c_ns:.1f}x   (end states agree to "
              f"{np.abs(y - r.final_state[0]).max():.1e} after {periods} periods)")


def fixed_early_stop(quick: bool) -> None:
    print("\n== 3. brute force with early stop (method=fixed, 300 periods) on (x_s, x_s') in (-3, 3)^2 ==")
    print("   (the default classification, shooting with an adaptive transient, is measured by bench/orbits.py)")
    n = 8 if quick else 16
    xs, vs = np.meshgrid(np.linspace(-3, 3, n), np.linspace(-3, 3, n), indexing="ij")
    for omega, eps in ((2.7, 0.005), (1.2, 0.02)):
        p = Params(omega=omega, eps1=eps, eps2=eps)
        y0 = pgtcore.initial_states(p, xs.ravel(), vs.ravel())
        full, tf = timed(pgtcore.evaluate, p, y0, method="fixed", n_transient=300, early_stop=False)
        fast, te = timed(pgtcore.evaluate, p, y0, method="fixed", n_transient=300, early_stop=True)
        same = np.mean(full.period == fast.period)
        print(f"omega={omega:4.1f} eps={eps:5.3f}: {len(y0)} cells; full {len(y0) / tf:6.1f} cells/s, early stop "
              f"{len(y0) / te:6.1f} cells/s ({tf / te:4.2f}x); mean transient {fast.transient_periods.mean():5.1f}/300; "
              f"same period {same:.1%}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    kernel_vs_scipy(args.quick)
    per_step_vs_c()
    fixed_early_stop(args.quick)


if __name__ == "__main__":
    main()
