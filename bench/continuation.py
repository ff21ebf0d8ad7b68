"""One 500-point branch with its bifurcations located, against brute force over the same values.

Continuation: the period-1 orbit at omega 2.7 continued in eps (eps1 = eps2) from 0.005 with a
fixed arclength step (ds = ds_max), 500 points, every fold / period doubling / Neimark-Sacker
/ grazing / contact-sequence change located to 1e-7 in arclength, on one core. Two models:
Fig. 10's variant (harmonic-frictionless-phase-0) and table1.

Brute force (the strongest baseline: pgtcore.evaluate with method "fixed", early stop once the
Poincare points repeat to 1e-8, up to 5000 periods, each value seeded from the previous
value's final state, one cell per value) over every 20th of the branch's eps values; its time
per value is projected to the 500 values (stated as projected). Brute force sees stable orbits
only and brackets a bifurcation by the scan step; continuation gives the unstable part and
the located points.

    .venv/bin/python bench/continuation.py [--points 500]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import pgtcore
from pgtcore.continuation import continue_orbit

BRUTE = dict(method="fixed", n_transient=5000, early_stop=True, early_stop_tol=1e-8, n_record=64)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=500)
    ap.add_argument("--ds", type=float, default=0.002)
    args = ap.parse_args()
    for model in ("harmonic-frictionless-phase-0", "table1"):
        p = pgtcore.Params(**pgtcore.preset_fields(model), eps1=0.005, eps2=0.005)
        y0 = pgtcore.initial_states(p, [1.05], [0.0])
        x = pgtcore.evaluate(p, y0, parallel=False).final_state[0]
        continue_orbit(p, x, 1, "eps", (0.0, 1.0), max_points=3)  # warm: kernels loaded
        t0 = time.perf_counter()
        br = continue_orbit(p, x, 1, "eps", (0.0, 1.0), ds=args.ds, ds_max=args.ds, max_points=args.points)
        t_cont = time.perf_counter() - t0
        kinds: dict[str, int] = {}
        for b in br.bifurcations:
            kinds[b.kind] = kinds.get(b.kind, 0) + 1
        worst = max((b.tolerance for b in br.bifurcations), default=float("nan"))
        values = br.values[::20]
        t0 = time.perf_counter()
        state = y0
        for v in values:
            r = pgtcore.evaluate(p.replace(eps1=float(v), eps2=float(v)), state, parallel=False, **BRUTE)
            state = r.final_state[:1] if np.isfinite(r.final_state).all() else y0
        t_brute = (time.perf_counter() - t0) / len(values) * len(br)
        print(f"{model}: {len(br)} points, eps {br.values.min():.4f}..{br.values.max():.4f}, stop {br.stop}, "
              f"{int((~br.stable).sum())} unstable, bifurcations {kinds}, bracket <= {worst:.1e}")
        print(f"  continuation {t_cont:.2f} s ({br.evaluations} period-map integrations, "
              f"{t_cont / len(br) * 1e3:.1f} ms/point); goal <= 30 s")
        print(f"  brute force {t_brute:.1f} s projected from {len(values)} values "
              f"(stable orbits only, events bracketed by the step {np.median(np.abs(np.diff(br.values))):.1e}); "
              f"ratio {t_brute / t_cont:.1f}")


if __name__ == "__main__":
    main()
