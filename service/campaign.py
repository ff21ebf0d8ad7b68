"""Campaign orchestration: run a study's blocks on a Dask cluster, resumably.

The client keeps only a bounded wave of futures in flight (twice the cluster's threads),
so memory on both sides stays flat whatever the study size. Progress lives in the store
(one marker per finished block), so a crash, a killed worker, Ctrl-C or a reboot resumes
with `resume=True` and recomputes nothing that was finished.
"""

from __future__ import annotations

import os
import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable, Iterator

from distributed import Client, LocalCluster, as_completed

from api.spec import StudySpec
from worker.blocks import evaluate_block
from worker.plugins import WarmKernels
from worker.postprocess import label_store
from worker.store import StudyStore
from worker.study import Study


@dataclass
class Progress:
    blocks_done: int
    blocks_total: int
    cells_done: int
    cells_total: int
    elapsed: float

    @property
    def eta(self) -> float | None:
        if self.cells_done == 0:
            return None
        rate = self.cells_done / max(self.elapsed, 1e-9)
        return (self.cells_total - self.cells_done) / rate


def pending_blocks(study: Study, store: StudyStore) -> list[tuple[int, int, int]]:
    done = store.done_blocks()
    if study.spec.mode == "continuation":
        columns = sorted({(0, bx, by) for _, bx, by in study.blocks()})
        n_scan = study.block_grid[0]
        return [c for c in columns if any((bs, c[1], c[2]) not in done for bs in range(n_scan))]
    return [b for b in study.blocks() if b not in done]


@contextmanager
def connect(scheduler: str | None = None, n_workers: int | None = None) -> Iterator[Client]:
    """A client to `scheduler`, or to a LocalCluster of worker processes with one thread
    each (Numba's threads stay at one per task; parallelism comes from the processes)."""
    if scheduler:
        with Client(scheduler) as client:
            yield client
        return
    workers = n_workers or os.cpu_count() or 1
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        yield client


def run_study(
    store_url: str,
    spec: StudySpec | dict | str | None = None,
    *,
    resume: bool = False,
    client: Client | None = None,
    scheduler: str | None = None,
    n_workers: int | None = None,
    on_progress: Callable[[Progress], None] | None = None,
    storage_options: dict | None = None,
) -> Progress:
    """Create (or, with resume, reopen) the study at `store_url`, compute what is left, then
    label attractors, link branches and store the catalogue, events and basin metrics."""
    store = StudyStore(store_url, storage_options)
    if resume:
        study = store.study()
    else:
        if spec is None:
            raise ValueError("spec: required unless resume=True")
        study = Study.from_spec(spec)
        store.create(study)
    if client is None:
        with connect(scheduler, n_workers) as own:
            return _run(study, store, own, on_progress)
    return _run(study, store, client, on_progress)


def _run(study: Study, store: StudyStore, client: Client, on_progress) -> Progress:
    client.register_plugin(WarmKernels())
    todo = pending_blocks(study, store)
    total_blocks = len(study.blocks())
    done_before = total_blocks - _count_blocks(study, todo)
    cells_total = study.spec.n_cells
    cells_before = sum(info["cells"] for info in store.block_info())
    started = time.perf_counter()
    progress = Progress(done_before, total_blocks, cells_before, cells_total, 0.0)
    threads = max(1, sum(client.nthreads().values()))
    queue = list(todo)
    pipeline = as_completed()
    for _ in range(min(len(queue), 2 * threads)):
        pipeline.add(_submit(client, store, queue.pop(0)))
    try:
        for future in pipeline:
            result = future.result()
            progress.blocks_done += _count_blocks(study, [result["block"]])
            progress.cells_done += result["cells"]
            progress.elapsed = time.perf_counter() - started
            if on_progress:
                on_progress(progress)
            if queue:
                pipeline.add(_submit(client, store, queue.pop(0)))
    except BaseException:
        for future in list(pipeline.futures):
            future.cancel()
        raise
    label_store(store.url, client=client, storage_options=store.storage_options)
    return progress


def _submit(client: Client, store: StudyStore, block: tuple[int, int, int]):
    return client.submit(evaluate_block, store.url, block, store.storage_options, pure=False, retries=3,
                         key=f"block-{'.'.join(map(str, block))}-{time.monotonic_ns()}")


def _count_blocks(study: Study, blocks: list[tuple[int, int, int]]) -> int:
    per = study.block_grid[0] if study.spec.mode == "continuation" else 1
    return len(blocks) * per
