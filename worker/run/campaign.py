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

from distributed import Client, LocalCluster
from distributed.security import Security

from api.spec import StudySpec
from .blocks import evaluate_block
from .plugins import WarmKernels
from . import orbit_continuation
from .postprocess import label_store
from .rounds import rounds
from ..store import StudyStore
from ..study import Study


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


class Interrupted(Exception):
    """The run stopped early on request (drain, cancel, lost scheduler); finished blocks are
    kept in the store and a resume continues from them."""


class BlockFailed(Exception):
    """A block raised on its worker (after Dask's retries): the study itself fails, unlike
    an interruption, which is re-queued."""


# should_stop() -> None to go on, or (reason, hard): hard also stops the blocks that are
# running, cooperatively (the store's cancel flag, checked by every block between slices)
StopCheck = Callable[[], "tuple[str, bool] | None"]

# How long running blocks get to notice the cancel flag (they check it every slice, ~1 s)
# before their workers are restarted, the last resort for a slice that overruns.
CANCEL_TIMEOUT = 30.0


def pending_blocks(study: Study, store: StudyStore) -> list[tuple[int, int, int]]:
    done = store.done_blocks()
    if study.spec.mode == "continuation":
        columns = sorted({(0, bx, by) for _, bx, by in study.blocks()})
        n_scan = study.block_grid[0]
        todo = [c for c in columns if any((bs, c[1], c[2]) not in done for bs in range(n_scan))]
    else:
        todo = [b for b in study.blocks() if b not in done]
    return rounds(study).pending(store, todo)


@contextmanager
def connect(scheduler: str | None = None, n_workers: int | None = None, *, dashboard_host: str = "127.0.0.1",
            timeout: float = 10.0, security: Security | None = None) -> Iterator[Client]:
    """A client to `scheduler`, or to a LocalCluster of worker processes with one thread
    each (a block's kernel calls run serially on its task's thread; parallelism comes from the
    processes).
    The local dashboard listens on loopback only: it has no authentication of its own.

    The local cluster speaks TLS with a certificate made for it at its start (distributed's
    `Security.temporary`, in memory only): another user of this machine who finds its
    loopback port can neither connect nor run code on its workers. An external `scheduler`
    takes `security` (or Dask's configuration, DASK_DISTRIBUTED__COMM__TLS__*)."""
    if scheduler:
        with Client(scheduler, timeout=timeout, security=security) as client:
            yield client
        return
    if n_workers is not None and n_workers < 1:
        raise ValueError(f"workers: must be >= 1, got {n_workers}")
    workers = n_workers or os.cpu_count() or 1
    # not dask's default scheduler: the service's queries (`.values` of a lazily opened store)
    # would otherwise ship every chunk read through the study workers, several times slower
    # (docs/performance.md); the campaign submits to this client explicitly
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=f"{dashboard_host}:0", security=Security.temporary()) as cluster, \
            Client(cluster, set_as_default=False) as client:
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
    should_stop: StopCheck | None = None,
    cancel_timeout: float = CANCEL_TIMEOUT,
) -> Progress:
    """Create (or, with resume, reopen) the study at `store_url`, compute what is left, then
    label attractors, link branches and store the catalogue, events and basin metrics.

    A resume first checks the data behind every progress marker (sizes as listed by the
    store) and recomputes the blocks whose chunks are missing or truncated; a root metadata
    that cannot be read is rebuilt from `spec` when one is given (the service passes the
    registry's). Once labelled, the study is sealed (StudyStore.record_checksums)."""
    if client is None:  # connect first: an unreachable scheduler must not leave an empty store behind
        if not resume and spec is not None:
            study = Study.from_spec(spec)  # but a bad spec is reported before a cluster starts,
            study.steps_per_period()  # an omega whose period cannot be counted too (a SpecError)
            spec = study.spec
        with connect(scheduler, n_workers) as own:
            return run_study(store_url, spec, resume=resume, client=own, on_progress=on_progress,
                             storage_options=storage_options, should_stop=should_stop, cancel_timeout=cancel_timeout)
    store = StudyStore(store_url, storage_options)
    if resume:
        if spec is not None and not store.root_readable():  # the spec (the registry's) lays it out again
            store.rebuild_root(Study.from_spec(spec))
        study = store.study()
        store.clear_cancel()  # a resumed study was cancelled before, perhaps
        store.verify(deep=False, repair=True)
        store.clear_checksums()  # changed from here on; sealed again once labelled
    else:
        if spec is None:
            raise ValueError("spec: required unless resume=True")
        study = Study.from_spec(spec)
        store.create(study)
    return _run(study, store, client, on_progress, should_stop, cancel_timeout)


def _run(study: Study, store: StudyStore, client: Client, on_progress, should_stop: StopCheck | None = None,
         cancel_timeout: float = CANCEL_TIMEOUT) -> Progress:
    client.register_plugin(WarmKernels())
    todo = pending_blocks(study, store)
    total_blocks = len(study.blocks())
    done_before = _done_count(study, store)
    cells_total = study.spec.n_cells  # a sampled study with a target error: its budget, an upper bound
    cells_before = sum(info["cells"] for info in store.block_info())
    progress = Progress(done_before, total_blocks, cells_before, cells_total, 0.0)
    wave = _Wave(study, store, client, progress, on_progress, should_stop, cancel_timeout)
    wave.run(todo)  # a resumed sampled study first finishes the round it was in
    rounds(study).further_rounds(study, store, client, lambda: wave.run(pending_blocks(study, store)), wave.check_stop)
    label_store(store.url, client=client, storage_options=store.storage_options)
    if study.spec.orbit_continuation is not None and not orbit_continuation.done(store):
        # one task on a worker: a branch is sequential along its arclength
        client.submit(orbit_continuation.run, store.url, store.storage_options, pure=False).result()
    return progress


def _done_count(study: Study, store: StudyStore) -> int:
    """Blocks done, counted as progress counts them: a continuation column only when all its
    scan chunks are (it is resubmitted whole and then counts whole)."""
    done = store.done_blocks()
    if study.spec.mode != "continuation":
        return len(done)
    per = study.block_grid[0]
    columns = {(bx, by) for _, bx, by in study.blocks()}
    return per * sum(all((bs, bx, by) in done for bs in range(per)) for bx, by in columns)


class _Wave:
    """Runs a list of blocks on the cluster with a bounded number in flight (twice the
    cluster's threads), watching for stops; progress accumulates over calls."""

    def __init__(self, study: Study, store: StudyStore, client: Client, progress: Progress, on_progress,
                 should_stop: StopCheck | None, cancel_timeout: float) -> None:
        self.study, self.store, self.client, self.progress = study, store, client, progress
        self.on_progress, self.should_stop, self.cancel_timeout = on_progress, should_stop, cancel_timeout
        self.started = time.perf_counter()

    def run(self, blocks: list[tuple[int, int, int]]) -> None:
        client, store, study, progress = self.client, self.store, self.study, self.progress
        threads = max(1, sum(client.nthreads().values()))
        queue = list(blocks)
        inflight = set()
        for _ in range(min(len(queue), 2 * threads)):
            inflight.add(_submit(client, store, queue.pop(0)))
        try:
            while inflight:
                # poll rather than block on the next result: a stop, a cancel or a lost
                # scheduler is noticed within a second, not after the slowest block
                finished = [f for f in inflight if f.done()]
                if not finished:
                    time.sleep(0.2)
                for future in finished:
                    inflight.discard(future)
                    if future.status == "error":
                        err = future.exception()
                        raise BlockFailed(f"{future.key}: {type(err).__name__}: {err}") from err
                    result = future.result()
                    if result.get("cancelled"):  # a cancel flag left by another run: not done
                        raise Interrupted("cancelled by request")
                    progress.blocks_done += _count_blocks(study, [result["block"]])
                    progress.cells_done += result["cells"]
                    progress.elapsed = time.perf_counter() - self.started
                    if self.on_progress:
                        self.on_progress(progress)
                    if queue:
                        inflight.add(_submit(client, store, queue.pop(0)))
                self.check_stop(inflight)
        except BaseException:
            for future in list(inflight):
                future.cancel()
            raise

    def check_stop(self, inflight: set | None = None) -> None:
        stop = self.should_stop() if self.should_stop else None
        if stop is not None:
            reason, hard = stop
            _abandon(self.client, self.store, inflight or set(), hard, self.cancel_timeout)
            if inflight:
                inflight.clear()
            raise Interrupted(reason)


def _submit(client: Client, store: StudyStore, block: tuple[int, int, int]):
    return client.submit(evaluate_block, store.url, block, store.storage_options, pure=False, retries=3,
                         key=f"block-{'.'.join(map(str, block))}-{time.monotonic_ns()}")


def _abandon(client: Client, store: StudyStore, futures: set, hard: bool, timeout: float = CANCEL_TIMEOUT) -> None:
    """Drop the study's blocks from the cluster.

    Soft (drain, lost scheduler): pending and running blocks are released; a running one
    may still finish and record itself. Hard (cancel): the store's cancel flag is set and
    every block in flight returns within one slice without writing a marker; only blocks
    still running after `timeout` (a slice that overruns) get their workers restarted, the
    last resort, since Dask cannot interrupt a running task (their other tasks are
    rescheduled; blocks are idempotent)."""
    if hard and futures:
        store.request_cancel()
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not all(f.done() for f in futures):
            time.sleep(0.1)
        stuck = {f.key for f in futures if not f.done()}
        if stuck:
            try:
                busy = [w for w, ks in client.processing().items() if stuck & set(ks)]
                client.restart_workers(busy, timeout=30, raise_for_error=False)
            except Exception:  # scheduler gone: nothing left to stop
                pass
    for f in futures:
        f.cancel()


def _count_blocks(study: Study, blocks: list[tuple[int, int, int]]) -> int:
    per = study.block_grid[0] if study.spec.mode == "continuation" else 1
    return len(blocks) * per
