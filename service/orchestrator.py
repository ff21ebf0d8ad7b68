"""Runs queued studies on the shared Dask cluster and keeps them alive across faults.

One supervisor thread per process:
* connects to the scheduler (or starts the LocalCluster) and, when the connection is lost,
  interrupts the running studies, reconnects with exponential backoff and lets them resume;
* renews the leases of this process's studies, returns studies whose owner died (lease
  expired) to the queue, and claims queued studies atomically (service.registry);
* never dies of a failing database call: it logs, waits and tries again.

A study thread runs one study. It stops at once (within a polling interval) on a drain,
a cancel, a lost scheduler or a lost lease; what its blocks finished is in the store and a
resume recomputes nothing of it. Registry writes that fail (database outage) are retried
until they succeed, so a study never stays `running` after its thread has ended.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
import os
import socket
import threading
import time
import uuid
from contextlib import ExitStack
from typing import Callable

from distributed import Client
from sqlalchemy.exc import SQLAlchemyError

from worker.run.campaign import BlockFailed, Interrupted, Progress, connect, run_study
from .registry import CANCELLED, DONE, FAILED, Registry, now
from .settings import Settings

log = logging.getLogger("pgt.orchestrator")

# a study interrupted this many times in a row (crash loops) is failed rather than re-queued
MAX_RUNS = 50

_LOST = (asyncio.CancelledError, concurrent.futures.CancelledError, ConnectionError, TimeoutError)


class Orchestrator:
    def __init__(self, registry: Registry, settings: Settings) -> None:
        self.registry = registry
        self.settings = settings
        self.owner = f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"
        self.client: Client | None = None
        self._cluster = ExitStack()
        self._threads: dict[str, threading.Thread] = {}
        self._interrupt: dict[str, str] = {}  # study -> why the supervisor wants it stopped
        self._stop = threading.Event()
        self._loop: threading.Thread | None = None
        self.scheduler_ok = False
        self.scheduler_error: str | None = None
        self._dashboard: str | None = None
        self.reconnects = 0
        # cleared while the kernels compile at start (service.kernels): studies wait for the
        # one compilation instead of every worker compiling the same code at once
        self.gate = threading.Event()
        self.gate.set()

    # -- lifecycle ----------------------------------------------------------------------------
    def start(self) -> None:
        self._loop = threading.Thread(target=self._supervise, name="pgt-orchestrator", daemon=True)
        self._loop.start()

    def stop(self) -> None:
        """Drain: running studies stop taking blocks and go back to the queue (the next
        start, or another service process, resumes them); blocks already on workers may
        finish and are recorded, or are abandoned and recomputed later (idempotent)."""
        self._stop.set()
        deadline = time.monotonic() + self.settings.drain_seconds + 5
        for t in list(self._threads.values()):
            t.join(timeout=max(0.1, deadline - time.monotonic()))
        if self._loop:
            self._loop.join(timeout=5)
        self._disconnect()

    @property
    def dashboard_link(self) -> str | None:
        """As found when the client connected: asking the client asks the scheduler (a blocking
        `identity` RPC), which a request handler must never wait for."""
        return self._dashboard if self.client is not None else None

    def running(self) -> list[str]:
        return [sid for sid, t in list(self._threads.items()) if t.is_alive()]

    def healthy(self) -> bool:
        c = self.client
        return c is not None and c.status == "running"

    # -- supervisor -----------------------------------------------------------------------
    def _connect(self) -> None:
        if self.settings.scheduler:
            client = Client(self.settings.scheduler, timeout=5, set_as_default=False,
                            security=self.settings.scheduler_security())
        else:
            client = self._cluster.enter_context(
                connect(None, self.settings.workers, dashboard_host=self.settings.dashboard_host))
        try:
            self._dashboard = client.dashboard_link
        except Exception:  # noqa: BLE001 -- no dashboard (or the scheduler went at once): none to show
            self._dashboard = None
        self.client = client

    def _disconnect(self) -> None:
        client, self.client = self.client, None
        self.scheduler_ok = False
        if client is not None and self.settings.scheduler:
            try:
                client.close(timeout=5)
            except Exception:
                pass
        self._cluster.close()
        self._cluster = ExitStack()

    def _supervise(self) -> None:
        backoff = 0.5
        last_beat = 0.0
        while not self._stop.is_set():
            if not self.healthy():
                if self.client is not None:
                    log.warning("scheduler connection lost; interrupting %s", self.running())
                    self.scheduler_ok = False
                    self._interrupt_all("scheduler connection lost", wait=10)
                    self._disconnect()
                try:
                    self._connect()
                    self.reconnects += 1
                    backoff = 0.5
                    self.scheduler_error = None
                except Exception as err:
                    self.scheduler_ok = False
                    self.scheduler_error = f"{type(err).__name__}: {err}"
                    log.warning("cannot reach the scheduler (%s); retrying in %.1f s", err, backoff)
                    self._stop.wait(backoff)
                    backoff = min(backoff * 2, 30.0)
                    continue
            self.scheduler_ok = True
            try:
                if time.monotonic() - last_beat > self.settings.lease_seconds / 4:
                    self._heartbeat()  # before the takeover: our own leases must not look expired
                    last_beat = time.monotonic()
                    self.registry.requeue_expired()
                while (len(self.running()) < self.settings.max_running and not self._stop.is_set()
                       and self.gate.is_set()):
                    rec = self.registry.claim_next(self.owner, self.settings.lease_seconds)
                    if rec is None:
                        break
                    if rec.id in self.running():
                        # its lease ran out while the registry could not be written and it was
                        # requeued; the claim made it ours again, and the thread that runs it goes
                        # on (a second run would write the same store at once)
                        log.warning("study %s: re-claimed while still running here; one run goes on", rec.id)
                        continue
                    t = threading.Thread(target=self._run_one, args=(rec.id,), name=f"study-{rec.id}", daemon=True)
                    self._threads[rec.id] = t
                    t.start()
            except SQLAlchemyError as err:  # database outage: the loop waits it out
                log.warning("registry unavailable: %s", err.__class__.__name__)
            except Exception:
                log.exception("orchestrator loop")
            self._threads = {k: t for k, t in self._threads.items() if t.is_alive()}
            self._stop.wait(0.3)

    def _heartbeat(self) -> None:
        for sid in self.running():
            if not self.registry.renew(sid, self.owner, self.settings.lease_seconds):
                self._interrupt.setdefault(sid, "lease lost")

    def _interrupt_all(self, reason: str, wait: float) -> None:
        running = self.running()
        for sid in running:
            self._interrupt.setdefault(sid, reason)
        deadline = time.monotonic() + wait
        for sid in running:
            t = self._threads.get(sid)
            if t:
                t.join(timeout=max(0.1, deadline - time.monotonic()))

    # -- one study ----------------------------------------------------------------------------
    def _persist(self, what: str, write: Callable[[], object]) -> None:
        """Retry a registry write through a database outage: a study's final state must
        not be lost because the database was away when the study ended."""
        delay = 0.5
        give_up = None
        while True:
            try:
                write()
                return
            except SQLAlchemyError as err:
                if self._stop.is_set():
                    give_up = give_up or time.monotonic() + 5
                    if time.monotonic() > give_up:  # the lease expires; the next owner resumes
                        log.error("could not record %s: %s", what, err.__class__.__name__)
                        return
                log.warning("registry write (%s) failed, retrying: %s", what, err.__class__.__name__)
                time.sleep(delay)
                delay = min(delay * 2, 10.0)

    def _run_one(self, study_id: str) -> None:
        try:
            self._run_study(study_id)
        except Exception:  # never silently: the state is booked in _run_study
            log.exception("study thread %s", study_id)
        finally:
            self._interrupt.pop(study_id, None)

    def _run_study(self, study_id: str) -> None:
        rec = self.registry.get(study_id)
        if rec is None:  # deleted between its claim and here: nothing to run
            return
        store = self.settings.store(study_id)
        if self.settings.local_stores:
            self.settings.store_path(study_id).parent.mkdir(parents=True, exist_ok=True)
        resume = store.has_data()  # a store that lost its root metadata is rebuilt, not created anew
        last_write = [0.0]
        last_check = [0.0]
        settings = self.settings

        def on_progress(p: Progress) -> None:
            t = time.monotonic()
            if t - last_write[0] > 0.5 or p.blocks_done == p.blocks_total:
                last_write[0] = t
                activity = p.activity.as_dict() if p.activity else None
                try:  # progress is in the store; the registry copy may lag through an outage
                    if not self.registry.renew(study_id, self.owner, settings.lease_seconds,
                                               blocks_done=p.blocks_done, cells_done=p.cells_done, rate=p.rate,
                                               activity=activity):
                        self._interrupt.setdefault(study_id, "lease lost")
                except SQLAlchemyError:
                    pass

        def should_stop() -> tuple[str, bool] | None:
            if self._stop.is_set():
                return ("service stopping", False)
            if study_id in self._interrupt:
                return (self._interrupt[study_id], False)
            if not self.healthy():
                return ("scheduler connection lost", False)
            t = time.monotonic()
            if t - last_check[0] > 1.0:
                last_check[0] = t
                try:
                    current = self.registry.get(study_id)
                except SQLAlchemyError:
                    return None
                if current is None or current.cancel_requested:
                    return ("cancelled by request", True)
            return None

        try:
            if (rec.runs or 0) > MAX_RUNS:
                raise RuntimeError(f"interrupted {rec.runs} times; resume it by request once the cause is fixed")
            progress = run_study(store.url, rec.spec, resume=resume, client=self.client, on_progress=on_progress,
                                 should_stop=should_stop, storage_options=store.storage_options,
                                 cancel_timeout=settings.cancel_seconds)
        except Interrupted as why:
            self._after_interrupt(study_id, str(why))
            return
        except Exception as err:
            if not isinstance(err, BlockFailed) and (self._stop.is_set() or not self.healthy()
                                                     or isinstance(err, _LOST) or study_id in self._interrupt):
                reason = self._interrupt.get(study_id) or ("service stopping" if self._stop.is_set()
                                                            else f"interrupted: {type(err).__name__}")
                self._after_interrupt(study_id, reason)
                return
            log.exception("study %s failed", study_id)
            error = f"{type(err).__name__}: {err}"  # bound here: `err` is unbound once the except block ends
            self._persist("failure", lambda: self.registry.transition(
                study_id, FAILED, owner=self.owner, finished_at=now(), error=error))
            return
        self._persist("completion", lambda: (
            self.registry.renew(study_id, self.owner, settings.lease_seconds, blocks_done=progress.blocks_done,
                                cells_done=progress.cells_done,
                                activity=progress.activity.as_dict() if progress.activity else None),
            self.registry.transition(study_id, DONE, owner=self.owner, finished_at=now())))

    def _after_interrupt(self, study_id: str, reason: str) -> None:
        if reason == "cancelled by request":
            self._persist("cancel", lambda: self.registry.transition(
                study_id, CANCELLED, owner=self.owner, finished_at=now(), error=reason))
        elif reason == "lease lost":
            log.warning("study %s: lease lost, another process owns it now", study_id)
        else:  # drain or lost scheduler: back to the queue, resumed by whoever claims it next
            log.info("study %s interrupted (%s); re-queued", study_id, reason)
            self._persist("re-queue", lambda: self.registry.release(study_id, self.owner, error=f"resuming: {reason}"))

    def delete_store(self, study_id: str) -> None:
        self.settings.store(study_id).delete()
