"""Helpers shared by the tests of every layer: the small study the service and drill tests
submit, and `direct` (the same cells without Dask or a store)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

import pgtcore
from worker.study import Study

# Fig. 17's case (eps 0.14, F 0.1) at three omegas on a 6 x 4 grid: 72 cells, 6 blocks, seconds
SMALL_SPEC = {
    "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
    "scan": {"name": "omega", "values": [4.4, 4.3, 4.2]},
    "grid": {"x": {"coord": "x_s", "num": 6}, "y": {"coord": "v_s", "num": 4}},
    "integration": {"n_transient": 60, "n_record": 16, "steps_per_period": 128},
    "store": {"chunk_scan": 1, "chunk_x": 3, "chunk_y": 4},
}


def direct(spec: dict, k: int) -> SimpleNamespace:
    """pgtcore.evaluate on every initial value of `spec` at scan index k, without Dask or a
    store, block by block on one thread as the workers do (orbits found by earlier cells
    of a block are offered to later ones, so the tiling is part of the result's history):
    fields flattened x-major over the whole grid."""
    study = Study.from_spec(spec)
    _, nx, ny = study.shape
    parts: dict[str, np.ndarray] = {}
    _, bxs, bys = study.block_grid
    for bx in range(bxs):
        for by in range(bys):
            _, xs, ys = study.block_slices((0, bx, by))
            r = pgtcore.evaluate(study.params_at(k), study.initial_states(xs, ys), parallel=False,
                                 **study.spec.integration.kernel_settings())
            for name in ("period", "motion", "poincare", "dsr", "lyapunov", "final_state", "transient_periods"):
                values = r[name].reshape((xs.stop - xs.start, ys.stop - ys.start) + r[name].shape[1:])
                if name not in parts:
                    parts[name] = np.empty((nx, ny) + r[name].shape[1:], dtype=r[name].dtype)
                parts[name][xs, ys] = values
    return SimpleNamespace(**{name: v.reshape((nx * ny,) + v.shape[2:]) for name, v in parts.items()})
