"""The NetCDF export (GET /studies/{id}/export?format=netcdf, service.deps.netcdf_file ->
worker.queries.write_netcdf) is written chunk by chunk: its peak memory does not grow with
the study's size.

The stores are synthetic (a real study this size takes hours): laid out by the worker's own
StudyStore.create, every cell array filled chunk by chunk with random values (incompressible,
the worst case for the writer's buffers). Each export runs in a fresh process that reports
its peak resident memory (VmHWM) over what it had before the export. Measured on the
2-core machine (docs/guide.md): 16 MB of arrays +58 MiB, 64 MB +63 MiB, 255 MB +83 MiB (the rest
grows with the number of chunks, dask's graph, not with the bytes)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zarr

from worker.store import StudyStore
from worker.study import Study

ROOT = Path(__file__).resolve().parents[2]
# the peak from /proc's VmHWM, this process image's own high-water mark (ru_maxrss carries the
# forking parent's across exec: a child of pytest would report pytest's size)
EXPORT = """
import json, sys
from worker import queries
def hwm():
    return next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmHWM"))
base = hwm()
ds = queries.dataset(sys.argv[1])
queries.write_netcdf(ds, sys.argv[2])
print(json.dumps({"nbytes": int(ds.nbytes), "grown": hwm() - base}))
"""


def synthetic_store(url: str, nx: int) -> None:
    spec = {"params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
            "scan": {"name": "omega", "values": [4.4, 4.3, 4.2, 4.1]},
            "grid": {"x": {"coord": "x_s", "num": nx}, "y": {"coord": "v_s", "num": 32}},
            "integration": {"n_transient": 60, "n_record": 64, "steps_per_period": 128},
            "store": {"chunk_scan": 1, "chunk_x": 32, "chunk_y": 32}}
    study = Study.from_spec(spec)
    StudyStore(url).create(study)
    root = zarr.open_group(url, mode="r+")
    rng = np.random.default_rng(0)
    for name in list(root.array_keys()):
        a = root[name]
        if a.shape[:3] != tuple(study.shape):
            continue
        cs, cx = a.chunks[:2]
        for i in range(0, a.shape[0], cs):
            for j in range(0, a.shape[1], cx):
                shape = (cs, min(cx, a.shape[1] - j)) + a.shape[2:]
                if a.dtype.kind == "f":
                    v = rng.standard_normal(shape)
                elif a.dtype.kind == "b":
                    v = rng.random(shape) < 0.5
                else:
                    v = rng.integers(0, 3, shape)
                a[i:i + cs, j:j + shape[1]] = v.astype(a.dtype)


def exported(tmp_path: Path, nx: int) -> dict:
    url = str(tmp_path / f"s{nx}.zarr")
    synthetic_store(url, nx)
    out = subprocess.run([sys.executable, "-c", EXPORT, url, str(tmp_path / f"s{nx}.nc")], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_export_memory_does_not_grow_with_the_study(tmp_path):
    small, large = exported(tmp_path, 64), exported(tmp_path, 256)
    print(f"export peak: {small['nbytes'] / 1e6:.0f} MB of arrays +{small['grown'] / 2**20:.0f} MiB, "
          f"{large['nbytes'] / 1e6:.0f} MB +{large['grown'] / 2**20:.0f} MiB")
    assert large["nbytes"] > 3.5 * small["nbytes"] > 50e6
    # built in memory, the larger export would need at least its 64 MB of arrays, 48 MB more than
    # the smaller one; chunk by chunk it needs a few chunks (a chunk of poincare: 1.6 MB) and the graph
    assert large["grown"] - small["grown"] < 16 * 2**20, (small, large)
    assert large["grown"] < 128 * 2**20, large
