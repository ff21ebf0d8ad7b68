"""Every cell decided: the defaults (shooting, fates past the predictability horizon) against a
20,000-period brute force with early stop, and that brute force against itself.

At each point (one parameter set, a grid over (-3, 3)^2 in (x_s, x_s') for every planet
alike, its cells evaluated serially as a Dask worker does, the points on a pool of 2
processes):

* brute force A: 20,000 transient periods at most, stopped once the Poincare points repeat
  to 1e-8 (early_stop), then a 256-period record classified by a strict repeat or by the
  exponent: what a careful user runs to settle every transient. A cell that record leaves
  unresolved (or calls chaotic with lambda T <= 3 chaos_tol) is then given the defaults' torus test (pgtcore.torus: a closed
  invariant curve over 512 further periods, on which the map rotates), its periods counted
  in A's steps: without it A cannot label a torus (Table 1's eps 0.035 lies past a
  Neimark-Sacker point), and a baseline that cannot resolve what the defaults label is no
  baseline there. The steps ratio is printed with and without that test's periods;
* brute force B, the noise floor: the same with 257 steps per period instead of 256 and a
  1e-12 kick to every initial x_s. Two honest brute forces agree per cell only where the
  dynamics determines the fate at double precision: their agreement is the ceiling any
  method can be held to per cell;
* the defaults: cells past their horizon on a transient chaotic set stopped but for
  `fate_samples` of them per point, followed to escape; fractions as t -> infinity, and at
  A's 20,000 periods (each past-horizon cell on its set with probability exp(-kappa (T -
  entry)), else through the set's exit distribution): the fractions A can be compared with,
  since A's own fractions are those at 20,000, its cells still on a chaotic set then
  counting as chaotic or unresolved.

Printed per point and in total: cells left undetermined; cells stored chaotic that brute
force A settles; per-cell agreement (class and period) on the cells the defaults call
predictable, beside the noise floor (A vs B) on the same cells and on all; every basin
fraction at 20,000 periods (by class and period; chaotic and unresolved together, since a
cell on a chaotic set at 20,000 is one or the other for A) against A's with both standard
errors, and as t -> infinity for reference; RK4 steps (tangents
counted) of the defaults against A's; and a projection of the full Fig. 14 study (500 omegas
x 60 x 60 cells) from a measured sample at the full study's follow share.

    .venv/bin/python bench/fates.py [--grid 16] [--quick] [--save results.npz]
"""

from __future__ import annotations

import argparse
import math
import os
import time
from multiprocessing import get_context

import numpy as np

import pgtcore
from pgtcore.torus import RECORD, invariant_curve_evidence
from pgtcore.vocabulary import TRANSIENT_LABEL, UNDETERMINED_LABEL, Fate, Motion, Reason
from worker.attractors import asymptotic_fractions, fractions_at, label_cells, resolve_fates

SECT42 = dict(eps1=0.14, eps2=0.14, F1=0.1, F2=0.1)
POINTS = {  # name: params; the multistable window of Sect. 4.2 and two points near Table 1's eps 0.035
    "omega 4.4": dict(omega=4.4, **SECT42),
    "omega 4.14": dict(omega=4.14, **SECT42),
    "omega 4.02": dict(omega=4.02, **SECT42),
    "omega 3.9": dict(omega=3.9, **SECT42),
    "T1 eps 0.035": dict(omega=2.7, eps1=0.035, eps2=0.035),
    "T1 eps 0.0465": dict(omega=2.7, eps1=0.0465, eps2=0.0465),
}
BRUTE = dict(method="fixed", n_transient=20_000, early_stop=True, early_stop_tol=1e-8, n_record=256)
FLOOR = dict(BRUTE, steps_per_period=257)
KICK = 1e-12
FIG14_OMEGAS, FIG14_SIDE = 500, 60
FATE_SAMPLES = pgtcore.Integration().fate_samples


def states(params: pgtcore.Params, num: int, kick: float = 0.0) -> np.ndarray:
    xs, vs = np.meshgrid(np.linspace(-3, 3, num), np.linspace(-3, 3, num), indexing="ij")
    return pgtcore.initial_states(params, xs.ravel() + kick, vs.ravel())


def run_point(args: tuple[str, dict, int, str]) -> dict:
    name, kw, num, which = args
    p = pgtcore.Params(**kw)
    started = time.perf_counter()
    if which == "defaults":
        r = pgtcore.evaluate(p, states(p, num), parallel=False)
    elif which == "brute":
        r = pgtcore.evaluate(p, states(p, num), parallel=False, **BRUTE)
    else:
        r = pgtcore.evaluate(p, states(p, num, KICK), parallel=False, **FLOOR)
    out = {k: r[k] for k in ("motion", "period", "reason", "steps", "fate", "transient_periods", "lyapunov",
                             "fate_entry")}
    if which != "defaults":
        out["motion"], out["steps"] = out["motion"].copy(), out["steps"].copy()
        out["torus_steps"] = label_tori(p, r, out["motion"], out["steps"])
    n = p.n_planets
    out["poincare"] = r.poincare[:, :, [0, n]]
    out["chaos_box"] = r.chaos_box
    out["seconds"] = time.perf_counter() - started
    return out


def label_tori(p: pgtcore.Params, r: pgtcore.Evaluation, motion: np.ndarray, steps: np.ndarray) -> int:
    """A brute force's unresolved (or barely chaotic) cells on a closed invariant curve over
    the next torus.RECORD periods (the defaults' own test) made quasi-periodic, in place; their
    periods added to `steps`; returns the steps that test cost."""
    # and chaotic records whose exponent is within 3 chaos_tol of zero: over a 256-period record
    # the torus of Table 1 at eps 0.035 reads lambda T 0.011-0.012 (A's 20 "chaotic" cells there,
    # each quasi-periodic for B), while a chaotic record cannot keep the curve's cyclic order
    marginal = (motion == Motion.CHAOTIC) & (r["lyapunov"] * 2 * np.pi / p.omega <= 3 * pgtcore.Integration().chaos_tol)
    rows = np.flatnonzero(((motion == Motion.UNDETERMINED) & (r["reason"] != Reason.TRANSIENT)) | marginal)
    for i in rows:
        record = pgtcore.stroboscopic(p, r["final_state"][i], RECORD, steps_per_period=r.steps_per_period)
        if invariant_curve_evidence(record).quasiperiodic:
            motion[i] = Motion.QUASIPERIODIC
    steps[rows] += RECORD * r.steps_per_period
    return int(len(rows) * RECORD * r.steps_per_period)


def classes(motion: np.ndarray, period: np.ndarray) -> np.ndarray:
    """A cell's class as brute force can tell it: P<n>, chaotic, quasi-periodic, or '?' (not resolved)."""
    return np.array([f"P{q}" if m == Motion.PERIODIC else "chaos" if m == Motion.CHAOTIC else
                     "QP" if m == Motion.QUASIPERIODIC else "?" for m, q in zip(motion, period)])


def fate_fractions(r: dict, periods: float | None = None) -> tuple[dict[str, tuple[float, float]], np.ndarray]:
    """The defaults' fractions by class with standard errors (as t -> infinity, or at
    `periods` with 'chaos' the chaotic, the undetermined and those still on a chaotic set
    then, as brute force counts them), and the labels."""
    labels, catalogue = label_cells(r["poincare"], r["period"], r["motion"])
    labels, _, sets = resolve_fates(labels, r["fate"], r["chaos_box"], r["motion"], times=r["transient_periods"],
                                    entry=r["fate_entry"], reason=r["reason"])
    names = {a.label: str(classes(np.array([a.motion]), np.array([a.period]))[0]) for a in catalogue}
    targets = list(names) + [UNDETERMINED_LABEL]
    if periods is None:
        f, err = asymptotic_fractions(labels, sets, targets)
    else:
        f, err, on_set, on_set_err = fractions_at(labels, sets, targets, periods, r["transient_periods"],
                                                  r["fate_entry"], r["motion"])
        names[UNDETERMINED_LABEL] = names[TRANSIENT_LABEL] = "chaos"
        targets, f, err = targets + [TRANSIENT_LABEL], np.append(f, on_set), np.append(err, on_set_err)
    out: dict[str, list[float]] = {}
    for t, fi, ei in zip(targets, f, err):
        key = names.get(t, "?")
        acc = out.setdefault(key, [0.0, 0.0])
        acc[0] += fi
        acc[1] += ei * ei  # the parts' errors as independent: the sum's is the root of their squares
    return {k: (v[0], math.sqrt(v[1])) for k, v in out.items()}, labels


def z_rows(fr: dict[str, tuple[float, float]], ca: np.ndarray) -> tuple[float, list[str]]:
    """Each class's fraction against brute force A's (binomial error), in combined standard errors."""
    worst, rows = 0.0, []
    for k in sorted(set(fr) | set(np.unique(ca)) - {"?"}):
        fa = float((ca == k).mean())
        sa = math.sqrt(fa * (1 - fa) / len(ca))
        fd, sd = fr.get(k, (0.0, 0.0))
        z = abs(fd - fa) / math.sqrt(sa * sa + sd * sd) if sa + sd > 0 else (0.0 if fd == fa else math.inf)
        worst = max(worst, z)
        rows.append(f"{k}: {fd:.3f}+-{sd:.3f} vs {fa:.3f}+-{sa:.3f} (z {z:.1f})")
    return worst, rows


def compare(name: str, d: dict, a: dict, b: dict) -> dict:
    ca, cb, cd = classes(a["motion"], a["period"]), classes(b["motion"], b["period"]), classes(d["motion"], d["period"])
    cells = len(ca)
    fr, labels = fate_fractions(d)
    at, _ = fate_fractions(d, float(BRUTE["n_transient"]))
    predictable = (d["fate"] == Fate.PREDICTABLE) & (cd != "?")
    resolved_a = ca != "?"
    both = predictable & resolved_a
    agree = (cd == ca)[both].mean() if both.any() else math.nan
    floor_same = (ca == cb)[both].mean() if both.any() else math.nan
    floor_all = (ca == cb)[resolved_a & (cb != "?")].mean()
    false_chaos = int(((d["motion"] == Motion.CHAOTIC) & np.isin(a["motion"], (Motion.PERIODIC,
                                                                            Motion.QUASIPERIODIC))).sum())
    other_class = int((both & (cd != ca) & (cd != "chaos")).sum())
    undetermined = float((labels == UNDETERMINED_LABEL).mean())
    undetermined_asym = fr.get("?", (0.0, 0.0))[0]
    worst_asym, rows = z_rows(fr, ca)
    # at A's own time, A's chaotic and unresolved cells together: a cell on a chaotic set then is either
    worst, rows_at = z_rows(at, np.where(ca == "?", "chaos", ca))
    steps_d, steps_a = int(d["steps"].sum()), int(a["steps"].sum())
    torus_a = int(a["torus_steps"])
    print(f"\n== {name}: {cells} cells; past horizon {(labels == TRANSIENT_LABEL).sum()} "
          f"(followed {(d['fate'] == Fate.FOLLOWED).sum()}), predictable and resolved {predictable.sum()}")
    print(f"undetermined: {undetermined:.1%} of cells, {undetermined_asym:.1%} as t -> inf; brute force A leaves "
          f"{(~resolved_a).mean():.1%} unresolved ({(ca == 'chaos').mean():.1%} chaotic, {(ca == 'QP').mean():.1%} "
          f"quasi-periodic at 20,000)")
    print("defaults' classes: " + ", ".join(f"{k} {v}" for k, v in zip(*np.unique(cd, return_counts=True)))
          + " | A's: " + ", ".join(f"{k} {v}" for k, v in zip(*np.unique(ca, return_counts=True))))
    print(f"stored chaotic that A settles: {false_chaos}; predictable cells in another class than A: {other_class}")
    print(f"per-cell agreement on predictable cells: {agree:.2%} of {both.sum()} | noise floor A vs B on them "
          f"{floor_same:.2%}, on all A-resolved {floor_all:.2%}")
    print(f"fractions at {BRUTE['n_transient']:,} periods vs A ('chaos': chaotic or unresolved): "
          + "; ".join(rows_at))
    print("fractions (t -> inf) vs A (for reference: A's are at 20,000): " + "; ".join(rows))
    print(f"RK4 steps: defaults {steps_d:.3e}, A {steps_a:.3e}: {steps_a / max(steps_d, 1):.2f}x fewer "
          f"({(steps_a - torus_a) / max(steps_d, 1):.2f}x without A's torus test); "
          f"wall {d['seconds']:.1f} s vs {a['seconds']:.1f} s")
    return {"cells": cells, "undetermined": undetermined, "undetermined_asym": undetermined_asym,
            "false_chaos": false_chaos, "other_class": other_class, "agree": agree, "both": int(both.sum()),
            "floor_same": floor_same, "floor_all": floor_all, "worst_z": worst, "worst_z_asym": worst_asym,
            "steps_d": steps_d,
            "steps_a": steps_a, "torus_a": torus_a, "agree_n": int((cd == ca)[both].sum())}


def fig14_sample(args: tuple[float, int]) -> dict:
    """One omega of Fig. 14 at the full study's follow share (fate_samples of 60 x 60 cells)."""
    omega, num = args
    p = pgtcore.Params(omega=omega, **SECT42)
    y0 = states(p, num)
    started = time.perf_counter()
    ev = pgtcore.evaluate(p, y0, parallel=False, settle=False)
    ev = pgtcore.settle_batch(p, ev, follow_share=min(1.0, FATE_SAMPLES / FIG14_SIDE ** 2))
    return {"seconds": time.perf_counter() - started, "cells": len(y0), "steps": int(ev.steps.sum())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=16, help="cells per side of each point's grid")
    ap.add_argument("--quick", action="store_true", help="4 points, a 12 x 12 grid, 6 omegas of Fig. 14")
    ap.add_argument("--save", help="npz of the per-point results")
    ap.add_argument("--fig14-only", action="store_true", help="only the Fig. 14 projection (minutes, not an hour)")
    ap.add_argument("--no-fig14", action="store_true", help="the points only, without the Fig. 14 projection")
    args = ap.parse_args()
    points = dict(list(POINTS.items())[:2] + list(POINTS.items())[4:5] + list(POINTS.items())[2:3]) \
        if args.quick else POINTS
    num = 12 if args.quick else args.grid
    ctx = get_context("spawn")
    with ctx.Pool(2) as pool:
        pool.map(run_point, [(n, kw, 2, w) for n, kw in list(points.items())[:2] for w in ("defaults", "brute")])
        if args.fig14_only:
            return fig14(pool, args)
        # the torus points' brute forces run all 20,000 periods of every cell: longest first
        slow_first = sorted(points.items(), key=lambda item: not item[0].startswith("T1"))
        jobs = [(n, kw, num, w) for n, kw in slow_first for w in ("brute", "floor", "defaults")]
        started = time.perf_counter()
        results = pool.map(run_point, jobs, chunksize=1)
        wall = time.perf_counter() - started
        by = {(j[0], j[3]): r for j, r in zip(jobs, results)}
        print(f"points: {', '.join(points)}; {num} x {num} cells each; all runs {wall:.0f} s on 2 processes")
        summary = [compare(n, by[(n, "defaults")], by[(n, "brute")], by[(n, "floor")]) for n in points]
        totals(points, summary)
        if not args.no_fig14:
            fig14(pool, args)
    if args.save:
        np.savez(args.save, **{f"{n}|{w}|{k}": v for (n, w), r in by.items() for k, v in r.items()
                              if isinstance(v, np.ndarray)})


def fig14(pool, args: argparse.Namespace) -> None:
    omegas = np.linspace(5.0, 0.1, 6 if args.quick else 12)
    started = time.perf_counter()
    sample = pool.map(fig14_sample, [(float(w), 12) for w in omegas], chunksize=1)
    sample_wall = time.perf_counter() - started
    cells = sum(s["cells"] for s in sample)
    per_cell = sum(s["seconds"] for s in sample) / cells
    hours = per_cell * FIG14_OMEGAS * FIG14_SIDE ** 2 / 2 / 3600
    steps_per_cell = sum(s["steps"] for s in sample) / cells
    print(f"Fig. 14 sample: {len(omegas)} omegas x 12 x 12 at follow share {FATE_SAMPLES}/{FIG14_SIDE ** 2}: "
          f"{per_cell * 1e3:.1f} ms and {steps_per_cell:.3g} RK4 steps per cell on one process "
          f"({sample_wall:.0f} s wall, load {os.getloadavg()[0]:.1f} at the end); the full study "
          f"({FIG14_OMEGAS} x {FIG14_SIDE} x {FIG14_SIDE}) projected at {hours:.1f} h on 2 processes (goal <= 8 h)")


def totals(points: dict, summary: list[dict]) -> None:
    total = {k: sum(s[k] for s in summary) for k in ("cells", "false_chaos", "other_class", "steps_d", "steps_a",
                                                      "torus_a", "both", "agree_n")}
    und = sum(s["undetermined"] * s["cells"] for s in summary) / total["cells"]
    und_asym = sum(s["undetermined_asym"] * s["cells"] for s in summary) / total["cells"]
    print(f"\n== all {len(points)} points, {total['cells']} cells")
    print(f"undetermined cells {und:.2%} (goal <= 1 %), as t -> inf {und_asym:.2%}; stored chaotic that settle "
          f"{total['false_chaos']}; predictable in another class {total['other_class']} (goals 0)")
    print(f"per-cell agreement on predictable cells {total['agree_n'] / max(total['both'], 1):.2%} of {total['both']} "
          f"(goal >= 99.5 %); noise floor per point: "
          + ", ".join(f"{s['floor_same']:.1%}/{s['floor_all']:.1%}" for s in summary) + " (predictable / all)")
    print("largest |fraction at 20,000 - A's| in combined standard errors per point: "
          + ", ".join(f"{s['worst_z']:.1f}" for s in summary) + " (goal <= 2); as t -> inf against A's at 20,000: "
          + ", ".join(f"{s['worst_z_asym']:.1f}" for s in summary))
    print(f"RK4 steps: {total['steps_a'] / max(total['steps_d'], 1):.2f}x fewer than brute force A (goal >= 5x); "
          f"{(total['steps_a'] - total['torus_a']) / max(total['steps_d'], 1):.2f}x without A's torus test")


if __name__ == "__main__":
    main()
