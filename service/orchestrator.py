"""Runs queued studies on the shared Dask cluster, records progress durably, and on start
re-queues whatever a previous process left running (those studies resume from their
stores' progress markers)."""

from __future__ import annotations

import logging
import shutil
import threading
import time
from contextlib import ExitStack

from distributed import Client

from .campaign import Progress, connect, run_study
from .registry import CANCELLED, DONE, FAILED, RUNNING, Registry, now
from .settings import Settings

log = logging.getLogger("pgt.orchestrator")


class Cancelled(Exception):
    pass


class Orchestrator:
    def __init__(self, registry: Registry, settings: Settings) -> None:
        self.registry = registry
        self.settings = settings
        self._stack = ExitStack()
        self.client: Client | None = None
        self._threads: dict[str, threading.Thread] = {}
        self._stop = threading.Event()
        self._loop: threading.Thread | None = None

    def start(self) -> None:
        self.registry.requeue_interrupted()
        self.client = self._stack.enter_context(connect(self.settings.scheduler, self.settings.workers))
        self._loop = threading.Thread(target=self._run_loop, name="pgt-orchestrator", daemon=True)
        self._loop.start()

    def stop(self) -> None:
        self._stop.set()
        if self._loop:
            self._loop.join(timeout=10)
        self._stack.close()

    @property
    def dashboard_link(self) -> str | None:
        return getattr(self.client, "dashboard_link", None) if self.client else None

    def running(self) -> list[str]:
        return [sid for sid, t in self._threads.items() if t.is_alive()]

    def _run_loop(self) -> None:
        while not self._stop.is_set():
            try:
                while len(self.running()) < self.settings.max_running:
                    rec = self.registry.next_queued()
                    if rec is None:
                        break
                    self.registry.transition(rec.id, RUNNING, started_at=now(), error=None)
                    t = threading.Thread(target=self._run_one, args=(rec.id,), name=f"study-{rec.id}", daemon=True)
                    self._threads[rec.id] = t
                    t.start()
            except Exception:  # the loop must survive a failing database call
                log.exception("orchestrator loop")
            self._stop.wait(0.3)

    def _run_one(self, study_id: str) -> None:
        rec = self.registry.get(study_id)
        path = self.settings.store_path(study_id)
        path.parent.mkdir(parents=True, exist_ok=True)
        resume = (path / "zarr.json").exists()
        last_write = [0.0]

        def on_progress(p: Progress) -> None:
            if self._stop.is_set():
                raise Cancelled("service stopping")
            t = time.monotonic()
            if t - last_write[0] > 0.5 or p.blocks_done == p.blocks_total:
                last_write[0] = t
                rate = p.cells_done / p.elapsed if p.elapsed > 0 else None
                self.registry.update(study_id, blocks_done=p.blocks_done, cells_done=p.cells_done, rate=rate)
                if self.registry.get(study_id).cancel_requested:
                    raise Cancelled("cancelled by request")

        try:
            progress = run_study(str(path), rec.spec, resume=resume, client=self.client, on_progress=on_progress)
            self.registry.update(study_id, blocks_done=progress.blocks_done, cells_done=progress.cells_done)
            self.registry.transition(study_id, DONE, finished_at=now())
        except Cancelled as why:
            if self._stop.is_set():
                return  # stays RUNNING in the registry: re-queued and resumed by the next start
            self.registry.transition(study_id, CANCELLED, finished_at=now(), error=str(why))
        except Exception as err:  # a failed study must not take the service down
            log.exception("study %s failed", study_id)
            self.registry.transition(study_id, FAILED, finished_at=now(), error=f"{type(err).__name__}: {err}")

    def delete_store(self, study_id: str) -> None:
        path = self.settings.store_path(study_id)
        if path.exists():
            shutil.rmtree(path)
