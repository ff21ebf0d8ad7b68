"""Converged classification vs brute force on a reduced Fig. 14 study (Sect. 4.2).

omega 5.0 -> 0.1 in steps of 0.1 and 0.05 (51 values), 16 x 16 initial values over
(-3, 3)^2 (every planet alike), eps = 0.14, F = 0.1: 13,056 cells. Each omega value is one
block evaluated serially, as a Dask worker does, on a pool of 2 processes, once with the
defaults (adaptive transient, shooting) and once by brute force (3000 transient periods,
64 recorded). Prints, from this one run: the share of cells with the same class and period
where brute force converged (periodic by repeat, or chaotic by its exponent), RK4 steps
per cell, wall time, cells left undetermined, and the projection to the full Fig. 14 study
(tests/data/paper_fig14.yaml, 1.8 M cells) on this machine.

    .venv/bin/python bench/orbits.py [--quick] [--save results.npz]
"""

from __future__ import annotations

import argparse
import time
from multiprocessing import get_context

import numpy as np

import pgtcore

SECT42 = dict(eps1=0.14, eps2=0.14, F1=0.1, F2=0.1)
FIG14_CELLS = 500 * 60 * 60


def block(args: tuple[float, int, dict]) -> dict:
    omega, num, settings = args
    p = pgtcore.Params(omega=omega, **SECT42)
    xs, vs = np.meshgrid(np.linspace(-3, 3, num), np.linspace(-3, 3, num), indexing="ij")
    y0 = pgtcore.initial_states(p, xs.ravel(), vs.ravel())
    started = time.perf_counter()
    r = pgtcore.evaluate(p, y0, parallel=False, **settings)
    return {"omega": omega, "seconds": time.perf_counter() - started, "motion": r.motion, "period": r.period,
            "steps": r.steps, "dsr": r.dsr, "transient": r.transient_periods, "reason": r.reason,
            "captured": r.captured, "x": r.poincare[:, 0, 0]}


def run(omegas: np.ndarray, num: int, settings: dict, pool) -> tuple[list[dict], float]:
    started = time.perf_counter()
    out = pool.map(block, [(float(w), num, settings) for w in omegas], chunksize=1)
    return out, time.perf_counter() - started


def stack(results: list[dict], key: str) -> np.ndarray:
    return np.concatenate([r[key] for r in results])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="9 omega values, 8 x 8 cells")
    parser.add_argument("--save", help="write the per-cell results to this .npz")
    args = parser.parse_args()
    omegas = np.round(np.concatenate([np.arange(5.0, 0.05, -0.1), [0.05]]), 4)
    num = 16
    if args.quick:
        omegas, num = omegas[::6], 8
    brute_settings = dict(method="fixed", n_transient=3000, n_record=64)
    with get_context("spawn").Pool(2) as pool:
        pool.map(block, [(4.4, 2, {}), (4.4, 2, dict(method="fixed", n_transient=2))])  # compile / load caches
        new, t_new = run(omegas, num, {}, pool)
        brute, t_brute = run(omegas, num, brute_settings, pool)
    m_new, p_new, m_b, p_b = (stack(new, "motion"), stack(new, "period"), stack(brute, "motion"), stack(brute, "period"))
    cells = len(m_new)
    converged = (m_b == pgtcore.Motion.PERIODIC) | (m_b == pgtcore.Motion.CHAOTIC)
    same = (m_new == m_b) & (p_new == p_b)
    agree = same[converged].mean()
    steps_new, steps_b = stack(new, "steps").mean(), stack(brute, "steps").mean()
    both_periodic = (m_new == 1) & (m_b == 1) & same
    dsr_gap = np.abs(stack(new, "dsr") - stack(brute, "dsr"))[both_periodic]
    undetermined = (m_new == pgtcore.Motion.UNDETERMINED).sum()
    print(f"reduced Fig. 14 study: {len(omegas)} omega values x {num} x {num} = {cells} cells, 2 processes")
    print(f"brute force converged (periodic by repeat or chaotic): {converged.sum()} cells ({converged.mean():.1%}); "
          f"undetermined {(m_b == 0).sum()}, quasi-periodic by evidence {(m_b == 2).sum()}")
    print(f"same class and period where brute force converged: {agree:.2%} ({(~same[converged]).sum()} cells differ)")
    print(f"RK4 steps per cell: defaults {steps_new:,.0f} vs brute force {steps_b:,.0f} -> {steps_b / steps_new:.1f}x fewer")
    print(f"wall time: defaults {t_new:.1f} s vs brute force {t_brute:.1f} s -> {t_brute / t_new:.1f}x")
    print(f"defaults: undetermined {undetermined} cells ({undetermined / cells:.2%}), reasons "
          f"{dict(zip(*np.unique(stack(new, 'reason')[m_new == 0], return_counts=True)))}; "
          f"assigned through an orbit of an earlier cell: {stack(new, 'captured').mean():.1%}; "
          f"mean transient {stack(new, 'transient').mean():.0f} periods")
    if both_periodic.any():
        print(f"DSR, periodic in both: max |difference| {dsr_gap.max():.2e} (defaults: over one orbit cycle; brute: 64 periods)")
    classes = {int(m): int(c) for m, c in zip(*np.unique(m_new, return_counts=True))}
    print(f"classes (defaults): {classes}")
    differ = np.flatnonzero(converged & ~same)
    per_value = np.repeat(omegas, num * num)
    for c in differ[:12]:
        print(f"  differs: omega {per_value[c]:.2f} cell {c % (num * num)}: defaults motion {m_new[c]} P{p_new[c]}, "
              f"brute motion {m_b[c]} P{p_b[c]}")
    rate = cells / t_new
    print(f"projection, full Fig. 14 (1.8 M cells) on this machine at {rate:.1f} cells/s: {FIG14_CELLS / rate / 3600:.1f} h "
          f"(brute force: {FIG14_CELLS / (cells / t_brute) / 3600:.1f} h)")
    if args.save:
        np.savez(args.save, omegas=omegas, **{f"new_{k}": stack(new, k) for k in ("motion", "period", "steps", "dsr")},
                 **{f"brute_{k}": stack(brute, k) for k in ("motion", "period", "steps", "dsr")})


if __name__ == "__main__":
    main()
