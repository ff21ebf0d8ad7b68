"""Helpers shared by the campaign and service tests."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

import pgtcore
from worker.study import Study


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
