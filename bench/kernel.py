"""Kernel benchmark, every number measured in this one run on this machine.

1. pgtcore.evaluate against a scipy solve_ivp (DOP853 + events) implementation of the same
   frictionless rectangular-stiffness model, at equal accuracy, on the same cells.
2. Per-step cost of the Numba RK4 step against the same step written in C (-O2).
3. Early-stop speed-up on Table 1 grids of initial values.
4. The SIMD lockstep kernel against the scalar one, steps/s per core on three workloads, the
   achieved GFLOP/s against the core's FP64 peak measured by bench/peak.c in the same run.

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
sys.path.insert(0, str(ROOT / "tests" / "physics"))

import pgtcore  # noqa: E402
from pgtcore import Params  # noqa: E402
from pgtcore import _kernel as K  # noqa: E402
from pgtcore.integration import LANE_WIDTHS, Integration, prepare  # noqa: E402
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


# useful flops of one RK4 step of N planets with every mesh in contact (the scalar kernel's
# operations): _rhs = 2N meshes x 4 (force) + N x 6 (three sums) + 12 (loads, bases) + N x 6
# (planet terms, accelerations) = 20 N + 12; RK4 = 4 rhs + 3 x 4N x 2 (stage arguments)
# + 4N x 7 (the update). N = 3: 444. The lockstep kernel executes both contact branches
# (4 more flops per mesh and rhs): 540, not counted.
def flops_per_step(n: int) -> int:
    return 4 * (20 * n + 12) + 3 * 4 * n * 2 + 4 * n * 7


def measured_peak() -> tuple[int, dict[str, float]]:
    """Doubles per vector register of the host (8 with AVX-512, 4 with AVX2) and the FP64
    rates of bench/peak.c's independent chains, measured now; (4, {}) without a C compiler."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return 4, {}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        lib_path = Path(tmp) / "peak.so"
        subprocess.run([cc, "-O2", "-march=native", "-shared", "-fPIC", "-o", str(lib_path),
                        str(ROOT / "bench" / "peak.c")], check=True)
        lib = ctypes.CDLL(str(lib_path))
        sink = ctypes.c_double()
        doubles = int(lib.vector_doubles())
        names = ("peak_zmm_fma", "peak_zmm_muladd", "peak_ymm_fma") if doubles == 8 else ("peak_ymm_fma",)
        for name in names:
            fn = getattr(lib, name)
            fn.restype = ctypes.c_double
            fn.argtypes = [ctypes.c_long, ctypes.POINTER(ctypes.c_double)]
            out[name] = max(fn(20_000_000, ctypes.byref(sink)) for _ in range(3))
    return doubles, out


def nominal_clock_ghz() -> float:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("cpu MHz"):
                return float(line.split(":")[1]) / 1000.0
    except OSError:
        pass
    return float("nan")


def lockstep_vs_scalar(quick: bool) -> None:
    print("\n== 4. SIMD lockstep kernel vs the scalar kernel, one thread (steps/s per core) ==")
    grid = 8 if quick else 16  # 64 / 256 cells: every width of lanes full
    xs, vs = np.meshgrid(np.linspace(-3, 3, grid), np.linspace(-3, 3, grid), indexing="ij")
    table1 = Params(omega=2.7, eps1=0.02, eps2=0.02)
    sect42 = Params(omega=4.4, eps1=0.14, eps2=0.14, F1=0.1, F2=0.1)
    periods = 60 if quick else 200
    workloads = {
        "Table 1, omega 2.7, eps 0.02 (contact loss), transient": (table1, dict(method="fixed", n_transient=periods,
                                                                               n_record=2)),
        "Sect. 4.2, omega 4.4, eps 0.14, F 0.1, transient": (sect42, dict(method="fixed", n_transient=periods,
                                                                         n_record=2)),
        "Sect. 4.2, omega 4.4, shooting (tangents: Newton, probes)": (sect42, dict(transient_budget=4 * periods)),
    }
    kernels = [("scalar", {})] + [(f"lockstep {w}", dict(lanes=w)) for w in LANE_WIDTHS]
    n = table1.n_planets
    fps = flops_per_step(n)
    doubles, peak = measured_peak()
    clock = nominal_clock_ghz()
    nominal = 2 * doubles * 2 * clock
    print(f"flops per RK4 step (N = {n}, useful): {fps}; nominal peak 2 FMA units x {doubles} doubles x 2 flops x "
          f"{clock:.2f} GHz (cpuinfo) = {nominal:.1f} GFLOP/s, without FMA (mul + add ports) "
          f"{2 * doubles * clock:.1f}")
    if peak:
        print("measured now (bench/peak.c, 12 independent chains): " + ", ".join(
            f"{k[5:]} {v / 1e9:.1f}" for k, v in peak.items()) + " GFLOP/s")
    for name, (p, kw) in workloads.items():
        y0 = pgtcore.initial_states(p, xs.ravel(), vs.ravel())
        for label, extra in kernels:  # compile / load caches; all cells (a few would run on the scalar kernel)
            kern = "scalar" if label == "scalar" else "lockstep"
            pgtcore.evaluate(p, y0, parallel=False, kernel=kern, **dict(kw, n_transient=2,
                             transient_budget=4), **extra)
        best: dict[str, float] = {}
        steps: dict[str, int] = {}
        results = {}
        for _ in range(3 if quick else 2):  # interleaved: the machine's load hits every kernel alike
            for label, extra in kernels:
                kern = "scalar" if label == "scalar" else "lockstep"
                share = {} if kern == "lockstep" else dict(share_orbits=False)
                r, t = timed(pgtcore.evaluate, p, y0, parallel=False, kernel=kern, **kw, **extra, **share)
                steps[label] = int(r.steps.sum())
                best[label] = max(best.get(label, 0.0), steps[label] / t)
                results[label] = r
        same = all(np.array_equal(results["scalar"].poincare, r.poincare, equal_nan=True)
                   and np.array_equal(results["scalar"].period, r.period) for r in results.values())
        print(f"-- {name}: {len(y0)} cells, {steps['scalar']:.3g} RK4 steps (tangents counted); results "
              f"bit-identical: {same}")
        for label, _ in kernels:
            rate = best[label]
            gflops = rate * fps / 1e9
            fma = peak.get("peak_zmm_fma", peak.get("peak_ymm_fma"))
            frac = f", {gflops / (fma / 1e9):5.1%} of the measured FMA peak" if fma else ""
            print(f"   {label:12s}: {rate:10.3e} steps/s  {best[label] / best['scalar']:5.2f}x  {gflops:5.2f} GFLOP/s "
                  f"({gflops / nominal:5.1%} of nominal{frac})")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--lockstep-only", action="store_true", help="only section 4")
    args = parser.parse_args()
    if args.lockstep_only:
        lockstep_vs_scalar(args.quick)
        return
    kernel_vs_scipy(args.quick)
    per_step_vs_c()
    fixed_early_stop(args.quick)
    lockstep_vs_scalar(args.quick)


if __name__ == "__main__":
    main()
