"""The task a Dask worker runs: evaluate one block of grid cells and write it to the store."""

from __future__ import annotations

import socket
import time

import numpy as np

import pgtcore

from .store import CELL_VARIABLES, StudyStore


def cell_outputs(r: pgtcore.Evaluation, poincare_index: list[int]) -> dict[str, np.ndarray]:
    """The store's per-cell variables from one evaluation (cells first)."""
    out = {name: r[name] for name in CELL_VARIABLES if name not in ("label", "poincare", "multiplier_re", "multiplier_im")}
    out["poincare"] = r.poincare[:, :, poincare_index]
    out["multiplier_re"] = r.multipliers.real
    out["multiplier_im"] = r.multipliers.imag
    return out


def evaluate_block(store_url: str, block: tuple[int, int, int], storage_options: dict | None = None) -> dict:
    """Compute block (scan chunk, x chunk, y chunk) and write it; idempotent.

    Grid mode: every cell starts from its own initial value at every scan value.
    Continuation mode: a block is a whole column along the scan axis (its scan index is
    ignored and the task covers every scan chunk in order); each cell's final state at one
    scan value seeds the next. A cell that diverged restarts from its grid initial value.
    """
    started = time.perf_counter()
    store = StudyStore(store_url, storage_options)
    study = store.study()
    root = store.group("r+")
    spec = study.spec
    integ = spec.integration
    _, bx, by = block
    scan_blocks = range(study.block_grid[0]) if spec.mode == "continuation" else [block[0]]
    idx = study.poincare_index()
    cells_done = 0
    state = None
    done = store.done_blocks() if spec.mode == "continuation" else set()
    for bs in scan_blocks:
        ss, xs, ys = study.block_slices((bs, bx, by))
        nx, ny = xs.stop - xs.start, ys.stop - ys.start
        start_states = study.initial_states(xs, ys)
        if (bs, bx, by) in done:  # resumed column: seed from the stored final states
            final = root["final_state"][ss.stop - 1, xs, ys].reshape(nx * ny, -1)
            bad = ~np.isfinite(final).all(axis=1)
            state = np.where(bad[:, None], start_states, final)
            continue
        out = {name: [] for name in CELL_VARIABLES if name != "label"}
        for k in range(ss.start, ss.stop):
            y0 = start_states if (spec.mode == "grid" or state is None) else state
            r = pgtcore.evaluate(study.params_at(k), y0, parallel=False, **integ.kernel_settings())
            final = r.final_state
            if spec.mode == "continuation":
                bad = ~np.isfinite(final).all(axis=1)
                state = np.where(bad[:, None], start_states, final)
            for name, values in cell_outputs(r, idx).items():
                out[name].append(values)
            cells_done += len(y0)
        for name, parts in out.items():
            data = np.stack(parts)  # (scan, cells, ...)
            data = data.reshape((len(parts), nx, ny) + data.shape[2:])
            root[name][ss, xs, ys] = data.astype(root[name].dtype)
        store.mark_done((bs, bx, by), {"block": [bs, bx, by], "cells": int(len(parts) * nx * ny),
                                       "seconds": time.perf_counter() - started, "host": socket.gethostname()})
    return {"block": block, "cells": cells_done, "seconds": time.perf_counter() - started}
