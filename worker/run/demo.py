"""A small study run end to end: a one-parameter scan in eps (Fig. 10 style) and a coarse
basin grid at one mesh frequency (Fig. 17 style), printed as tables."""

from __future__ import annotations

import argparse
import time

import numpy as np

import pgtcore
from pgtcore import Params, attractor_name


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--basin-size", type=int, default=12, help="initial values per axis of the basin grid")
    parser.add_argument("--omega", type=float, default=2.7)
    args = parser.parse_args(argv)

    base = Params(omega=args.omega)
    tables = pgtcore.mesh_tables(base)
    print(f"Table 1 train: contact ratios {tables.contact_ratio_sun:.4f} (sun-planet), "
          f"{tables.contact_ratio_ring:.4f} (planet-ring); mean sun-planet mesh stiffness "
          f"{tables.mean_sun_stiffness / base.face_width / 1e3:.2f} N/(mm um)")

    print(f"\nScan in eps = eps1 = eps2 at omega = {args.omega} from x = (D + static, 0):")
    print(f"{'eps':>7} {'response':>14} {'lyapunov':>9} {'DSR':>7} {'DIR':>7} {'BDIR':>7} {'x_s1 range':>18}")
    y0 = pgtcore.initial_states(base, [1.05], [0.0])
    started = time.perf_counter()
    for eps in (0.005, 0.02, 0.035, 0.06, 0.16, 0.24):
        r = pgtcore.evaluate(base.replace(eps1=eps, eps2=eps), y0)
        print(f"{eps:7.3f} {attractor_name(r.motion[0], r.period[0]):>14} {r.lyapunov[0]:9.4f} {r.dsr[0]:7.4f} "
              f"{r.dir[0]:7.4f} {r.bdir[0]:7.4f}   [{r.xs1_min[0]:6.3f}, {r.xs1_max[0]:6.3f}]")

    n = args.basin_size
    study = base.replace(eps1=0.14, eps2=0.14, F1=0.1, F2=0.1)
    xs, vs = np.meshgrid(np.linspace(-3, 3, n), np.linspace(-3, 3, n), indexing="ij")
    cells = pgtcore.initial_states(study, xs.ravel(), vs.ravel())
    r = pgtcore.evaluate(study, cells)
    print(f"\nBasin grid {n}x{n} over (x_s, x_s') in (-3, 3)^2 at omega = {args.omega}, eps = 0.14, F = 0.1:")
    kinds, counts = np.unique([attractor_name(m, p) for p, m in zip(r.period, r.motion)], return_counts=True)
    for kind, count in zip(kinds, counts):
        sel = np.array([attractor_name(m, p) == kind for p, m in zip(r.period, r.motion)])
        print(f"  {kind:>14}: {count / len(cells):6.1%} of cells, mean DSR {np.nanmean(r.dsr[sel]):.4f}")
    print(f"\n{len(cells) + 6} cells in {time.perf_counter() - started:.1f} s (includes first-call compilation)")


if __name__ == "__main__":
    main()
