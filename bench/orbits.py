"""The defaults (shooting, staged chaos verdicts) against the strongest brute force.

Brute force as a careful user runs it: up to 5000 transient periods, stopped early once
the Poincare points repeat to 1e-8 (early_stop), then a 256-period record classified by a
strict repeat or by the exponent. Three sets of blocks (each block: one parameter value,
its cells evaluated serially as a Dask worker does, on a pool of 2 processes):

- the reduced Fig. 14 study: eps 0.14, F 0.1, omega 5.0 -> 0.1 in steps of 0.1 (50 values),
  every planet alike over (-3, 3)^2;
- the Sect. 4.2 panel omegas (Fig. 16: 15 values), same grid;
- the Sect. 4.1 eps scan at omega 2.7 (Table 1, every 4th value of Fig. 10's scan), 3 x 3
  initial values around (x_s, v_s) = (1.05, 0).

Prints, measured in this one run: where brute force resolved a cell (periodic by repeat or
chaotic by its exponent), the share with the same class and period; the cells the
defaults leave undetermined and why (TRANSIENT: still chaotic at the budget while the
cell's set kept escaping, which brute force's 5000 periods also could not settle); RK4
steps (tangents counted) and wall time of both; the projection to the full Fig. 14 study.

    .venv/bin/python bench/orbits.py [--quick] [--grid N] [--kernel scalar|lockstep] [--save results.npz]

`--kernel` runs both methods on that kernel (default: the process's, PGT_KERNEL); with
`--kernel both` the defaults run on each kernel in turn and the wall times are compared.
"""

from __future__ import annotations

import argparse
import time
from multiprocessing import get_context

import numpy as np

import pgtcore

SECT42 = dict(eps1=0.14, eps2=0.14, F1=0.1, F2=0.1)
FIG16_OMEGAS = (4.4, 4.14, 4.08, 4.02, 3.65, 3.5, 3.2, 2.9, 2.74, 2.64, 2.4, 2.25, 2.05, 1.4, 0.82)
FIG10_EPS = tuple(np.round(np.concatenate([np.arange(0.0025, 0.06, 0.0025), np.arange(0.06, 0.5001, 0.005)]), 4)[::4])
FIG14_CELLS = 500 * 60 * 60
BRUTE = dict(method="fixed", n_transient=5000, early_stop=True, early_stop_tol=1e-8, n_record=256)


def block(args: tuple[str, float, int, dict]) -> dict:
    case, value, num, settings = args
    if case == "eps":
        p = pgtcore.Params(omega=2.7, eps1=value, eps2=value)
        xs, vs = np.meshgrid(np.linspace(0.95, 1.15, 3), np.linspace(-0.1, 0.1, 3), indexing="ij")
    else:
        p = pgtcore.Params(omega=value, **SECT42)
        xs, vs = np.meshgrid(np.linspace(-3, 3, num), np.linspace(-3, 3, num), indexing="ij")
    y0 = pgtcore.initial_states(p, xs.ravel(), vs.ravel())
    started = time.perf_counter()
    r = pgtcore.evaluate(p, y0, parallel=False, **settings)
    return {"seconds": time.perf_counter() - started, "motion": r.motion, "period": r.period, "steps": r.steps,
            "reason": r.reason, "transient": r.transient_periods, "value": np.full(len(y0), value)}


def stack(results: list[dict], key: str) -> np.ndarray:
    return np.concatenate([r[key] for r in results])


def compare(name: str, new: list[dict], brute: list[dict], t_new: float, t_brute: float) -> dict:
    m, p, mb, pb = stack(new, "motion"), stack(new, "period"), stack(brute, "motion"), stack(brute, "period")
    reason = stack(new, "reason")
    resolved_b = (mb == pgtcore.Motion.PERIODIC) | (mb == pgtcore.Motion.CHAOTIC)
    resolved = m != pgtcore.Motion.UNDETERMINED
    same = (m == mb) & (p == pb)
    both = resolved_b & resolved
    steps, steps_b = stack(new, "steps").sum(), stack(brute, "steps").sum()
    print(f"\n== {name}: {len(m)} cells")
    print(f"brute force resolved {resolved_b.sum()} ({resolved_b.mean():.1%}): periodic {(mb == 1).sum()}, "
          f"chaotic {(mb == 3).sum()}; undetermined {(mb == 0).sum()}, quasi-periodic {(mb == 2).sum()}")
    print(f"same class and period where both resolved: {same[both].mean():.2%} of {both.sum()} "
          f"({(~same[both]).sum()} differ); where brute force resolved: {same[resolved_b].mean():.2%}")
    left = resolved_b & ~resolved
    names = {int(r): pgtcore.Reason(int(r)).name for r in np.unique(reason)}
    why = {names[int(r)]: int(c) for r, c in zip(*np.unique(reason[left], return_counts=True))}
    print(f"brute-resolved cells left undetermined by the defaults: {left.sum()} {why}; of them brute force "
          f"called chaotic {(left & (mb == 3)).sum()}, periodic {(left & (mb == 1)).sum()}")
    periodic_b = mb == pgtcore.Motion.PERIODIC
    print(f"brute force's periodic cells ({periodic_b.sum()}): same period here {same[periodic_b].mean():.2%}, "
          f"undetermined here {(~resolved)[periodic_b].mean():.2%}, another class "
          f"{(periodic_b & resolved & ~same).sum()} cells")
    print(f"RK4 steps: defaults {steps:.3g} vs brute force {steps_b:.3g} -> {steps_b / steps:.2f}x fewer; "
          f"wall {t_new:.1f} s vs {t_brute:.1f} s -> {t_brute / t_new:.2f}x")
    values = stack(new, "value")
    for c in np.flatnonzero(both & ~same)[:6]:
        print(f"  differs: value {values[c]:g}: defaults motion {m[c]} P{p[c]} after {stack(new, 'transient')[c]}, "
              f"brute motion {mb[c]} P{pb[c]} after {stack(brute, 'transient')[c]}")
    return {"cells": len(m), "both": int(both.sum()), "same": int(same[both].sum()), "steps": float(steps),
            "steps_b": float(steps_b), "t": t_new, "t_b": t_brute}


def run(kernel: str | None, cases: dict, grid: int, saved: dict) -> tuple[float, float]:
    """Both methods on every case with `kernel` (None: the process default); prints the
    comparison and the Fig. 14 projection; returns the reduced Fig. 14 wall times."""
    pick = {} if kernel is None else {"kernel": kernel}
    print(f"\n#### kernel: {kernel or 'default'}")
    totals = []
    with get_context("spawn").Pool(2) as pool:
        # compile first, at the blocks' size: the lockstep kernel runs calls of a few cells on the
        # scalar one (pgtcore._kernel.lockstep.runs_in_lanes), so 2 x 2 cells left it to the timed runs
        quick = dict(n_transient=1, transient_budget=2, n_record=2)
        pool.map(block, [("omega", 4.4, grid, dict(quick, **pick)), ("omega", 4.4, grid, dict(BRUTE, n_transient=2, **pick))])
        for name, (case, values) in cases.items():
            runs = []
            for settings in (pick, dict(BRUTE, **pick)):
                started = time.perf_counter()
                runs.append((pool.map(block, [(case, float(v), grid, settings) for v in values], chunksize=1),
                             time.perf_counter() - started))
            (new, t_new), (brute, t_brute) = runs
            totals.append(compare(name, new, brute, t_new, t_brute))
            tag = f"{kernel or 'default'}_{case}{len(saved)}"
            saved.update({f"{tag}_{k}": stack(new, k) for k in ("motion", "period", "steps", "value")})
            saved.update({f"{tag}_brute_{k}": stack(brute, k) for k in ("motion", "period", "steps")})
    cells = sum(t["cells"] for t in totals)
    both = sum(t["both"] for t in totals)
    same = sum(t["same"] for t in totals)
    steps, steps_b = sum(t["steps"] for t in totals), sum(t["steps_b"] for t in totals)
    print(f"\n== all: {cells} cells; same class and period where both resolved {same / both:.2%} of {both}; "
          f"RK4 steps {steps_b / steps:.2f}x fewer than brute force with early stop")
    fig14_run = totals[0]
    rate = fig14_run["cells"] / fig14_run["t"]
    print(f"projection, full Fig. 14 (1.8 M cells) on this machine at {rate:.1f} cells/s: "
          f"{FIG14_CELLS / rate / 3600:.1f} h (brute force with early stop: "
          f"{FIG14_CELLS / (fig14_run['cells'] / fig14_run['t_b']) / 3600:.1f} h)")
    return fig14_run["t"], fig14_run["t_b"]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="every 5th Fig. 14 omega, every 3rd panel omega")
    parser.add_argument("--grid", type=int, default=8, help="initial values per axis of the Sect. 4.2 cases")
    parser.add_argument("--save", help="write the per-cell results to this .npz")
    parser.add_argument("--kernel", choices=("scalar", "lockstep", "both"), help="the kernel of both methods")
    args = parser.parse_args()
    kernels = ("scalar", "lockstep") if args.kernel == "both" else (args.kernel,)
    fig14 = tuple(np.round(np.arange(5.0, 0.05, -0.1), 4))
    panels, eps = FIG16_OMEGAS, FIG10_EPS
    if args.quick:
        fig14, panels, eps = fig14[::5], panels[::3], eps[::3]
    cases = {"reduced Fig. 14 (omega 5.0 -> 0.1)": ("omega", fig14), "Sect. 4.2 panel omegas": ("omega", panels),
             "Sect. 4.1 eps scan at omega 2.7": ("eps", eps)}
    saved: dict = {}
    walls = {}
    for kernel in kernels:
        walls[kernel] = run(kernel, cases, args.grid, saved)
    if len(walls) == 2:
        (k1, (t1, tb1)), (k2, (t2, tb2)) = walls.items()
        print(f"\n== kernels: reduced Fig. 14 wall time, defaults {k1} {t1:.1f} s vs {k2} {t2:.1f} s ({t1 / t2:.2f}x); "
              f"brute force {tb1:.1f} s vs {tb2:.1f} s ({tb1 / tb2:.2f}x)")
    if args.save:
        np.savez(args.save, **saved)


if __name__ == "__main__":
    main()
