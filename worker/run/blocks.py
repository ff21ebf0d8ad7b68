"""The task a Dask worker runs: evaluate one block of grid cells and write it to the store."""

from __future__ import annotations

import os
import socket
import time
from typing import Callable

import numpy as np

import pgtcore
from pgtcore.evaluate import KNOWN_ORBITS

from ..store import CELL_VARIABLES, POSTPROCESSED, StudyStore
from ..study import Study

# A slice is one pgtcore.evaluate call: the cancel flag is checked between slices, so its
# cost bounds how long a cancelled block keeps its worker busy (~1 s at ~5e6 RK4 steps/s
# per core). The slices share one KnownOrbits and are settled together (the transient-chaos
# rule looks at the whole block: pgtcore.settle_batch), so any slice size gives the result
# of one call on the whole block (tests/study/test_slices.py).
SLICE_STEPS = 5_000_000
MIN_SLICE, MAX_SLICE = 1, 64
# a running block tells how many of its cells are evaluated (StoreProgress.write_live) at most
# this often: one small object a block every few seconds, whatever the slice size
# (PGT_LIVE_SECONDS, read by each worker process: 0 writes after every slice, for the tests)
LIVE_SECONDS = float(os.environ.get("PGT_LIVE_SECONDS", "2"))


def cell_outputs(r: pgtcore.Evaluation, poincare_index: list[int]) -> dict[str, np.ndarray]:
    """The store's per-cell variables from one evaluation (cells first)."""
    out = {name: r[name] for name in CELL_VARIABLES if name not in POSTPROCESSED | {"poincare", "multiplier_re", "multiplier_im"}}
    out["poincare"] = r.poincare[:, :, poincare_index]
    out["multiplier_re"] = r.multipliers.real
    out["multiplier_im"] = r.multipliers.imag
    return out


def slice_cells(study: Study) -> int:
    """Cells per evaluate call, from the study's worst case per cell (its whole transient
    budget with shooting, at the most steps per period of its scan): a slice whose cells all
    run to the budget still ends within SLICE_STEPS, so a cancel is seen within ~1 s however
    the cells behave. Sizing from the minimum transient let one legal 16-cell slice of
    chaotic cells run for 35 s after a cancel. On the lockstep kernel a slice holds at least
    one group of lanes (32 cells: at the default budget 5000, 4.7e7 steps, ~2 s at its
    ~2.4e7 steps/s), since a slice of a few cells runs the scalar period and loses the lanes."""
    steps = int(study.worst_case_periods()) * int(study.steps_per_period().max())
    cells = SLICE_STEPS // max(steps, 1)
    cfg = pgtcore.Integration(**study.spec.integration.kernel_settings())
    if cfg.lockstep:  # one full group of lanes: fewer cells would run the scalar period (~2 s at budget 5000)
        cells = max(cells, cfg.lanes)
    return int(min(MAX_SLICE, max(MIN_SLICE, cells)))


def block_cells(study: Study, block: tuple[int, int, int]) -> int:
    """The cells of one block: its scan values times its initial values."""
    return int(np.prod([s.stop - s.start for s in study.block_slices(block)]))


class LiveCells:
    """A running block's cells evaluated so far, written to the store's live/ area at most
    every LIVE_SECONDS (and never for a block that ends sooner). Writing it is best effort: a
    store that refuses it costs the block nothing, and nothing here touches the block's
    data or marker."""

    def __init__(self, store: StudyStore, block: tuple[int, int, int], total: int) -> None:
        self.store, self.name, self.total = store, ".".join(map(str, block)), total
        self.before = 0  # cells of the scan values already finished
        self._last = time.monotonic()

    def __call__(self, rows: int) -> None:
        t = time.monotonic()
        if t - self._last < LIVE_SECONDS:
            return
        self._last = t
        try:
            self.store.write_live(self.name, {"cells": self.before + rows, "total": self.total, "at": time.time()})
        except Exception:  # noqa: BLE001 -- progress only: the block goes on without it
            pass


class Cancelled(Exception):
    """The study's cancel flag was seen between two slices."""


def follow_share(study: Study) -> float:
    """The share of a chaotic set's unpredictable cells a block follows on (pgtcore.settle_batch):
    fate_samples of the cells of one scan value, split over its blocks by their cells, so that
    a scan value follows ~fate_samples cells (at least one per set and block) however it is
    chunked. A sampled study counts one round's cells (its first round is judged alone)."""
    samples = int(study.spec.integration.fate_samples)
    if samples == 0:
        return 1.0
    cells = study.shape[1] * study.shape[2]
    if study.spec.samples is not None:
        cells = min(cells, study.spec.samples.round_size)
    return min(1.0, samples / max(cells, 1))


def evaluate_sliced(params: pgtcore.Params, y0: np.ndarray, settings: dict, size: int,
                    stop: Callable[[], bool] | None = None, share: float | None = None,
                    evaluated: Callable[[int], None] | None = None) -> pgtcore.Evaluation:
    """pgtcore.evaluate on all rows of `y0`, `size` cells per call, with one KnownOrbits
    shared by the calls: the same result as one call on all rows (later cells are offered
    the orbits earlier ones found, in the same order). `stop()` is asked before every slice;
    True raises Cancelled. Returns one Evaluation of all rows, the slices concatenated and
    (with shooting) settled once by `pgtcore.settle_batch` over the whole of them, its stages
    in slices of `size` cells too, with `stop()` asked before each. `evaluated(n)` is told
    the rows evaluated so far after every slice (progress only: it changes no result)."""
    cfg = pgtcore.Integration(**settings)
    known = pgtcore.KnownOrbits(params.n_planets, cfg.largest_period, KNOWN_ORBITS if cfg.share_orbits else 0)
    parts = []
    for i in range(0, len(y0), size):
        if stop is not None and stop():
            raise Cancelled()
        parts.append(pgtcore.evaluate(params, y0[i:i + size], parallel=False, known_orbits=known, settle=False,
                                      **settings))
        if evaluated is not None:
            evaluated(min(i + size, len(y0)))
    first = parts[0]
    out = {}
    for name in first.keys():
        value = first[name]
        out[name] = np.concatenate([p[name] for p in parts]) if isinstance(value, np.ndarray) else value
    whole = pgtcore.Evaluation(**out)
    if cfg.method != "shooting":
        return whole
    def cancelled() -> None:
        if stop is not None and stop():
            raise Cancelled()

    cancelled()
    return pgtcore.settle_batch(params, whole, known_orbits=known, slice_cells=size, between_slices=cancelled,
                                follow_share=share, **settings)


def evaluate_block(store_url: str, block: tuple[int, int, int], storage_options: dict | None = None) -> dict:
    """Compute block (scan chunk, x chunk, y chunk) and write it; idempotent.

    Grid mode: every cell starts from its own initial value at every scan value.
    Continuation mode: a block is a whole column along the scan axis (its scan index is
    ignored and the task covers every scan chunk in order); each cell's final state at one
    scan value seeds the next. A cell that diverged restarts from its grid initial value.

    Cancellation is cooperative: between slices the block looks for the study's cancel
    flag in the store (StudyStore.cancel) and, when set, returns at once with
    `cancelled: True` and without a marker for the unfinished scan chunk (the block is
    simply not done; a resume computes it again).
    """
    started = time.perf_counter()
    store = StudyStore(store_url, storage_options)
    study = store.study()
    root = store.group("r+")
    spec = study.spec
    settings = spec.integration.kernel_settings()
    size = slice_cells(study)
    share = follow_share(study)
    _, bx, by = block
    scan_blocks = range(study.block_grid[0]) if spec.mode == "continuation" else [block[0]]
    idx = study.poincare_index()
    cells_done = 0
    state = None
    done = store.done_blocks() if spec.mode == "continuation" else set()
    live = LiveCells(store, block, sum(block_cells(study, (b, bx, by)) for b in scan_blocks))
    try:
        for bs in scan_blocks:
            ss, xs, ys = study.block_slices((bs, bx, by))
            nx, ny = xs.stop - xs.start, ys.stop - ys.start
            start_states = study.initial_values.block_states(root, xs, ys)
            if (bs, bx, by) in done:  # resumed column: seed from the stored final states
                final = root["final_state"][ss.stop - 1, xs, ys].reshape(nx * ny, -1)
                bad = ~np.isfinite(final).all(axis=1)
                state = np.where(bad[:, None], start_states, final)
                continue
            out = {name: [] for name in CELL_VARIABLES if name not in POSTPROCESSED}
            for k in range(ss.start, ss.stop):
                y0 = start_states if (spec.mode == "grid" or state is None) else state
                r = evaluate_sliced(study.params_at(k), y0, settings, size, store.cancel_requested, share, live)
                final = r.final_state
                if spec.mode == "continuation":
                    bad = ~np.isfinite(final).all(axis=1)
                    state = np.where(bad[:, None], start_states, final)
                for name, values in cell_outputs(r, idx).items():
                    out[name].append(values)
                cells_done += len(y0)
                live.before += len(y0)
            for name, parts in out.items():
                data = np.stack(parts)  # (scan, cells, ...)
                data = data.reshape((len(parts), nx, ny) + data.shape[2:])
                root[name][ss, xs, ys] = data.astype(root[name].dtype)
            store.mark_done((bs, bx, by), {"block": [bs, bx, by], "cells": int(len(parts) * nx * ny),
                                           "seconds": time.perf_counter() - started, "host": socket.gethostname()})
    except Cancelled:
        return {"block": block, "cells": 0, "seconds": time.perf_counter() - started, "cancelled": True}
    return {"block": block, "cells": cells_done, "seconds": time.perf_counter() - started}
