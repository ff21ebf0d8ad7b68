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
from dataclasses import dataclass, field
from typing import Callable, Iterator

from distributed import Client, LocalCluster
from distributed.security import Security

from api.spec import StudySpec
from .activity import CONTINUATION, EMIT_SECONDS, INTEGRATING, LABELLING, Activity
from .blocks import block_cells, evaluate_block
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
    activity: Activity | None = field(default=None, repr=False)  # the phases, each with its rate and ETA

    @property
    def phase(self) -> str | None:
        current = self.activity.current if self.activity else None
        return current.name if current else None

    @property
    def rate(self) -> float | None:
        """Cells per second over the recent window (activity.WINDOW) of the integration."""
        return self.activity[INTEGRATING].rate() if self.activity else None

    @property
    def eta(self) -> float | None:
        """The running phase's ETA from its measured rate (None before it has one)."""
        current = self.activity.current if self.activity else None
        return current.eta() if current else None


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
    follow = study.spec.orbit_continuation is not None and not orbit_continuation.done(store)
    activity = Activity(cells_total, study.block_grid[0] + 1, follow)
    progress = Progress(done_before, total_blocks, cells_before, cells_total, 0.0, activity)
    store.clear_live()  # what a killed run left under way is not under way now
    activity.enter(INTEGRATING, done=cells_before)
    wave = _Wave(study, store, client, progress, on_progress, should_stop, cancel_timeout)
    wave.run(todo)  # a resumed sampled study first finishes the round it was in
    rounds(study).further_rounds(study, store, client, lambda: wave.run(pending_blocks(study, store)), wave.check_stop)
    store.clear_live()
    report = _Reporter(progress, on_progress, wave.started)
    activity.enter(LABELLING)
    report()

    def step(phase: str, done: int, total: int) -> None:
        if activity.current is not activity[phase]:
            activity.enter(phase, done, total)
        else:
            activity[phase].advance(done, total)
        report(force=done == total)

    label_store(store.url, client=client, storage_options=store.storage_options, on_step=step)
    if follow:
        activity.enter(CONTINUATION)
        report()
        # one task on a worker: a branch is sequential along its arclength
        future = client.submit(orbit_continuation.run, store.url, store.storage_options, pure=False)
        while not future.done():
            time.sleep(0.2)
            live = store.read_live(orbit_continuation.LIVE_NAME)
            if live is not None:
                activity[CONTINUATION].advance(int(live.get("done", 0)), int(live.get("total", 1)))
                activity[CONTINUATION].step = live.get("step") if isinstance(live.get("step"), dict) else None
            report()
        future.result()
        store.clear_live()
    activity.finish()
    report(force=True)
    return progress


class _Reporter:
    """Calls on_progress at once when forced, else at most every EMIT_SECONDS."""

    def __init__(self, progress: Progress, on_progress, started: float) -> None:
        self.progress, self.on_progress, self.started = progress, on_progress, started
        self.last = 0.0

    def due(self) -> bool:
        return time.perf_counter() - self.last >= EMIT_SECONDS

    def __call__(self, force: bool = False) -> None:
        t = time.perf_counter()
        self.progress.elapsed = t - self.started
        if not (force or t - self.last >= EMIT_SECONDS):
            return
        self.last = t
        if self.on_progress is not None:
            self.on_progress(self.progress)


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
        self.finished_cells = progress.cells_done  # of finished blocks, this run's and before
        self.live: dict[tuple[int, int, int], int] = {}  # running blocks: cells they report evaluated
        self.caps: dict[tuple[int, int, int], int] = {}

    def run(self, blocks: list[tuple[int, int, int]]) -> None:
        client, store, study, progress = self.client, self.store, self.study, self.progress
        threads = max(1, sum(client.nthreads().values()))
        queue = list(blocks)
        inflight: dict = {}  # future -> its block
        report = _Reporter(progress, self.on_progress, self.started)
        integrating = progress.activity[INTEGRATING] if progress.activity else None

        def submit() -> None:
            block = queue.pop(0)
            inflight[_submit(client, store, block)] = block

        for _ in range(min(len(queue), 2 * threads)):
            submit()
        try:
            while inflight:
                # poll rather than block on the next result: a stop, a cancel or a lost
                # scheduler is noticed within a second, not after the slowest block
                finished = [f for f in inflight if f.done()]
                if not finished:
                    time.sleep(0.2)
                for future in finished:
                    block = inflight.pop(future)
                    if future.status == "error":
                        err = future.exception()
                        raise BlockFailed(f"{future.key}: {type(err).__name__}: {err}") from err
                    result = future.result()
                    if result.get("cancelled"):  # a cancel flag left by another run: not done
                        raise Interrupted("cancelled by request")
                    self.live.pop(block, None)
                    progress.blocks_done += _count_blocks(study, [result["block"]])
                    self.finished_cells += result["cells"]
                    if queue:
                        submit()
                if finished or report.due():
                    self._read_live(list(inflight.values()))
                    progress.cells_done = max(progress.cells_done, self.finished_cells + sum(self.live.values()))
                    if integrating is not None:
                        integrating.advance(progress.cells_done)
                    report(force=bool(finished))
                self.check_stop(set(inflight))
        except BaseException:
            for future in list(inflight):
                future.cancel()
            raise

    def _read_live(self, blocks: list[tuple[int, int, int]]) -> None:
        """The cells the running blocks report (StoreProgress.write_live), each at most its
        block's cells and never less than seen before (a block retried after a lost worker
        starts from 0 again: its mark stands until the retry passes it)."""
        for block in blocks:
            live = self.store.read_live(".".join(map(str, block)))
            if live is None:
                continue
            try:
                cells = int(live["cells"])
            except (KeyError, TypeError, ValueError):
                continue
            cap = self.caps.get(block)
            if cap is None:
                cap = self.caps[block] = _column_cells(self.study, block)
            self.live[block] = max(self.live.get(block, 0), min(max(cells, 0), cap))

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


def _column_cells(study: Study, block: tuple[int, int, int]) -> int:
    """The cells a submitted block computes at most: a continuation column all its scan chunks."""
    if study.spec.mode != "continuation":
        return block_cells(study, block)
    return sum(block_cells(study, (bs, block[1], block[2])) for bs in range(study.block_grid[0]))


def _count_blocks(study: Study, blocks: list[tuple[int, int, int]]) -> int:
    per = study.block_grid[0] if study.spec.mode == "continuation" else 1
    return len(blocks) * per
