"""End-to-end campaign benchmark on this machine, measured in one run: a study of 20,480
cells through a LocalCluster (worker processes) into a Zarr store, against the kernel alone
(pgtcore.evaluate on Numba threads) on the same cells with the same settings.

Run: .venv/bin/python bench/campaign.py [--cells-per-axis 32] [--scan 20]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import pgtcore  # noqa: E402
from worker.run.campaign import connect, run_study  # noqa: E402
from worker.study import Study  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--cells-per-axis", type=int, default=32)
    parser.add_argument("--scan", type=int, default=20)
    args = parser.parse_args()
    n = args.cells_per_axis
    spec = {
        "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
        "scan": {"name": "omega", "start": 4.4, "stop": 3.5, "num": args.scan},
        "grid": {"x": {"coord": "x_s", "num": n}, "y": {"coord": "v_s", "num": n}, "planets": "all"},
        "integration": {"method": "fixed", "n_transient": 100, "n_record": 32, "steps_per_period": 128,
                        "early_stop": True},
        "store": {"chunk_scan": 1, "chunk_x": 32, "chunk_y": 32},
    }
    study = Study.from_spec(spec)
    cells = study.spec.n_cells
    print(f"study: {cells} cells ({args.scan} scan values x {n} x {n}), blocks of {study.chunks}, "
          f"{os.cpu_count()} cores")

    integ = study.spec.integration
    y0 = study.initial_states(slice(0, n), slice(0, n))
    pgtcore.evaluate(study.params_at(0), y0[:2], method="fixed", n_transient=1, n_record=2)
    t = time.perf_counter()
    for k in range(args.scan):
        pgtcore.evaluate(study.params_at(k), y0, **integ.kernel_settings())
    kernel = time.perf_counter() - t

    with tempfile.TemporaryDirectory() as tmp:
        url = str(Path(tmp) / "bench.zarr")
        t0 = time.perf_counter()
        with connect(n_workers=os.cpu_count()) as client:
            client.run(lambda: None)
            t1 = time.perf_counter()
            marks = {}

            def first(progress):
                marks["last"] = time.perf_counter()

            run_study(url, spec, client=client, on_progress=first)
            t2 = time.perf_counter()
        t3 = time.perf_counter()
        size = sum(f.stat().st_size for f in Path(url).rglob("*") if f.is_file())

    compute = t2 - t1
    blocks = marks["last"] - t1
    print(f"kernel only (pgtcore.evaluate, {os.cpu_count()} Numba threads): {cells / kernel:8.1f} cells/s")
    print(f"campaign, blocks computed and stored (cluster up):          {cells / blocks:8.1f} cells/s "
          f"(overhead {blocks / kernel - 1:+.1%})")
    print(f"campaign, + attractor labelling ({t2 - marks['last']:.1f} s):                  {cells / compute:8.1f} cells/s")
    print(f"campaign incl. cluster start and shutdown:                  {cells / (t3 - t0):8.1f} cells/s "
          f"(cluster start {t1 - t0:.1f} s)")
    print(f"overhead of Dask + Zarr + labelling vs kernel: {compute / kernel - 1:+.1%}; store {size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
