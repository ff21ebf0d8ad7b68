"""Basin stability by sampling against a regular grid, measured in one run on this machine.

The Fig. 17 omega values (4.4 and 4.14; eps 0.14, F 0.1, the default model): a sampled study
(uniform in (x_s, v_s) in (-3, 3)^2, every planet alike, as the paper's grid) adds rounds of
256 samples per omega value until every basin fraction's standard error is below 1 %, then
a regular grid with the same total number of cells, equally split between the two values,
runs through the same campaign engine, and finally the (equal) grids that reach 1 % at every
value by the same binomial measure. Printed: cells, wall time and worker utilisation (block
seconds / (workers x wall)) of each, every fraction with its standard error, and the cost of
one look of the stopping rule (labelling the computed samples of a value).

Run: .venv/bin/python bench/basin_stability.py [--target 0.01] [--workers 2]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import xarray as xr  # noqa: E402
from pgtcore.vocabulary import LABEL_NAMES, attractor_name  # noqa: E402

from worker.run.campaign import connect, run_study  # noqa: E402
from worker import queries  # noqa: E402
from worker.run.postprocess import sample_counts  # noqa: E402
from worker.store import StudyStore  # noqa: E402

BASE = {
    "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
    "scan": {"name": "omega", "values": [4.4, 4.14]},
    # a 16-period record (the classification's; 64 by default) keeps the run to minutes
    "integration": {"n_record": 16, "steps_per_period": 128},
}


def describe(ds: xr.Dataset) -> list[str]:
    table = queries.basin_stability(ds)
    lines = []
    for _, rows in table.groupby("scan_index"):
        parts = []
        for r in rows.itertuples():
            name = LABEL_NAMES.get(r.label) or attractor_name(r.motion, r.period)
            parts.append(f"{name} {r.fraction:.4f} +- {r.fraction_err:.4f}")
        worst = rows.fraction_err.max()
        stop = f", stop: {rows.stop.iloc[0]}" if "stop" in rows else ""
        lines.append(f"  omega {rows.scan.iloc[0]:g}: N = {rows.n.iloc[0]}, largest s.e. {worst:.4f}{stop}; "
                     + "; ".join(parts))
    return lines


def grid_spec(side: int) -> dict:
    return {**BASE, "grid": {"x": {"coord": "x_s", "start": -3, "stop": 3, "num": side},
                             "y": {"coord": "v_s", "start": -3, "stop": 3, "num": side}},
            "store": {"chunk_scan": 1, "chunk_x": 16, "chunk_y": 16}}


def timed(client, url: str, spec: dict, workers: int) -> tuple[xr.Dataset, float, float]:
    """The study's dataset, its wall time and the workers' utilisation."""
    t0 = time.perf_counter()
    run_study(url, spec, client=client)
    wall = time.perf_counter() - t0
    busy = sum(info.get("seconds", 0.0) for info in StudyStore(url).block_info())
    return xr.open_zarr(url), wall, busy / (workers * wall)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--target", type=float, default=0.01)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--budget", type=int, default=8192)
    args = parser.parse_args()
    sampled = {**BASE, "samples": {"sampler": "uniform", "coords": ["x_s", "v_s"],
                                   "bounds": {"x_s": [-3, 3], "v_s": [-3, 3]}, "seed": 17,
                                   "target_error": args.target, "max_samples": args.budget, "round_size": 256},
               "store": {"chunk_scan": 1, "chunk_x": 64, "chunk_y": 1}}
    with tempfile.TemporaryDirectory() as tmp, connect(n_workers=args.workers) as client:
        client.run(lambda: None)  # workers up before the clock starts
        ds, t_sampled, use = timed(client, f"{tmp}/sampled.zarr", sampled, args.workers)
        n = [int(v) for v in ds.n_computed.values]
        total = sum(n)
        rounds = max(n) // 256
        t0 = time.perf_counter()
        sample_counts(f"{tmp}/sampled.zarr", int(max(range(len(n)), key=lambda k: n[k])), max(n))
        look = time.perf_counter() - t0
        print(f"sampled, target s.e. {args.target:g} (rounds of 256, {args.workers} worker processes): "
              f"{total} cells ({' + '.join(map(str, n))}) in {t_sampled:.1f} s ({total / t_sampled:.1f} cells/s, "
              f"utilisation {use:.0%}, {rounds} rounds; one look of the stopping rule at N = {max(n)}: {look:.2f} s)")
        for line in describe(ds):
            print(line)

        def grid_run(side: int, name: str, why: str) -> tuple[xr.Dataset, int, float]:
            dg, wall, use = timed(client, f"{tmp}/{name}.zarr", grid_spec(side), args.workers)
            cells = int(dg.n_computed.values.sum())
            print(f"grid {side} x {side} per value ({why}): {cells} cells in {wall:.1f} s "
                  f"({cells / wall:.1f} cells/s, utilisation {use:.0%})")
            for line in describe(dg):
                print(line)
            return dg, cells, wall

        dg, _, _ = grid_run(max(1, round(math.sqrt(total / len(n)))), "grid", "same total")
        needed = []
        for _, rows in queries.basin_stability(dg).groupby("scan_index"):
            s = rows.fraction.to_numpy()
            needed.append(math.ceil(math.sqrt(math.ceil(float((s * (1 - s)).max()) / args.target**2))))
        side = max(needed)
        print(f"grid sides reaching s.e. {args.target:g} by the same binomial measure (from the fractions above): "
              f"{', '.join(map(str, needed))}; one grid serves every scan value: {side} x {side}")
        _, cells2, t_grid2 = grid_run(side, "grid2", "reaching the target")
        print(f"to s.e. {args.target:g} at both values: sampled {total} cells in {t_sampled:.1f} s, grid {cells2} cells "
              f"in {t_grid2:.1f} s ({cells2 / total:.2f}x the cells, {t_grid2 / t_sampled:.2f}x the wall time)")


if __name__ == "__main__":
    main()
