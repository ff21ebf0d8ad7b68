"""The first compilation of the Numba kernels, in its own process at service start.

Without it the first study sat at 0 % with no ETA for minutes while every worker compiled
the same code; now the service compiles once (Numba caches the machine code on disk, the
workers then load it in seconds) and says so: `GET /ready` and every waiting study carry
the phase "compiling kernels" with its step and elapsed time.
"""

from __future__ import annotations

import datetime
import json
import logging
import os
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable

from worker.run import lifeline

log = logging.getLogger("pgt.kernels")

# A warm-up that took this long compiled (a warm cache loads in seconds): its time is recorded
# (data_root/kernel-compiles.json, the last RECORDS), and status shows their median and the
# latest one's date as the typical first compile on this machine, not a guess (it varies with
# the machine's load: 200-230 s quiet, 460 s at load 7-19, on the project's 2-core machine).
COMPILED_SECONDS = 30.0
RECORDS = 10


def read_compiles(path: Path | None) -> dict | None:
    """{"seconds": median, "date": the latest's, "samples": n} of the recorded compiles, or None."""
    try:
        rows = [r for r in json.loads(path.read_text()) if isinstance(r, dict)] if path else []
        seconds = sorted(float(r["seconds"]) for r in rows)
        date = str(rows[-1]["date"]) if rows else None
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not seconds:
        return None
    return {"seconds": round(statistics.median(seconds), 1), "date": date, "samples": len(seconds)}


def record_compile(path: Path, seconds: float) -> None:
    try:
        rows = json.loads(path.read_text()) if path.exists() else []
        rows = rows if isinstance(rows, list) else []
    except (OSError, ValueError):
        rows = []
    rows = (rows + [{"seconds": round(seconds, 1), "date": datetime.date.today().isoformat(),
                     "load": round(os.getloadavg()[0], 1)}])[-RECORDS:]
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(json.dumps(rows))
    tmp.replace(path)


class KernelState:
    """Where the first compilation stands, as status and ready tell it. The status listener
    (service.status_listener, a process of its own) keeps a copy made from `snapshot()`:
    `_started` is CLOCK_MONOTONIC, one clock for every process of the machine, so both
    processes give the same elapsed time."""

    def __init__(self) -> None:
        self.state = "pending"  # pending | compiling | ready | failed
        self.step = 0
        self.steps = 4
        self.step_name = ""
        self.error: str | None = None
        self.seconds: float | None = None
        self._started: float | None = None
        self.measured: dict | None = None  # read_compiles: the typical first compile here

    @property
    def compiling(self) -> bool:
        return self.state == "compiling"

    def as_dict(self) -> dict:
        elapsed = self.seconds if self.seconds is not None else (
            time.monotonic() - self._started if self._started else 0.0)
        return {"state": self.state, "step": self.step, "steps": self.steps, "step_name": self.step_name,
                "elapsed_seconds": round(elapsed, 1),
                "typical_first_seconds": self.measured["seconds"] if self.measured else None,
                "typical_measured_on": self.measured["date"] if self.measured else None,
                "typical_samples": self.measured["samples"] if self.measured else 0,
                "error": self.error}

    def snapshot(self) -> dict:
        return {"state": self.state, "step": self.step, "steps": self.steps, "step_name": self.step_name,
                "error": self.error, "seconds": self.seconds, "started": self._started, "measured": self.measured}

    @classmethod
    def from_snapshot(cls, snap: dict) -> "KernelState":
        out = cls()
        out.state, out.step, out.steps, out.step_name = snap["state"], snap["step"], snap["steps"], snap["step_name"]
        out.error, out.seconds, out._started = snap["error"], snap["seconds"], snap["started"]
        out.measured = snap.get("measured")
        return out


class KernelWarmup(KernelState):
    def __init__(self, on_done: Callable[[], None] | None = None, record: Path | None = None) -> None:
        super().__init__()
        self._on_done = on_done
        self._record = record  # where this machine's compile times are kept (read_compiles)
        self.measured = read_compiles(record)
        self._proc: subprocess.Popen | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self.state = "compiling"
        self._started = time.monotonic()
        self._thread = threading.Thread(target=self._run, name="pgt-kernels", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            # it ends with the service, even a SIGKILLed one (worker/run/lifeline.py)
            self._proc = subprocess.Popen([sys.executable, "-m", "worker.run.warmup"], stdout=subprocess.PIPE,
                                          stderr=subprocess.STDOUT, text=True,
                                          env={**os.environ, lifeline.ENV: str(os.getpid())})
            tail: list[str] = []
            for line in self._proc.stdout:  # type: ignore[union-attr]
                words = line.split()
                if len(words) >= 2 and words[0] == "step":
                    i, n = words[1].split("/")
                    self.step, self.steps, self.step_name = int(i), int(n), " ".join(words[2:])
                else:
                    tail = (tail + [line.strip()])[-5:]
            rc = self._proc.wait()
            if rc == 0:
                self.state = "ready"
            else:
                self.state, self.error = "failed", f"exit {rc}: {' | '.join(tail)}"[:500]
                log.warning("kernel warm-up failed (%s); the workers compile on their own", self.error)
        except Exception as err:  # never blocks the studies: they compile on the workers then
            self.state, self.error = "failed", f"{type(err).__name__}: {err}"
        finally:
            self.seconds = time.monotonic() - (self._started or time.monotonic())
            if self.state == "ready" and self._record is not None and self.seconds >= COMPILED_SECONDS:
                try:
                    record_compile(self._record, self.seconds)
                    self.measured = read_compiles(self._record)
                except OSError as err:
                    log.warning("could not record the compile time: %s", err)
            if self._on_done:
                self._on_done()

    def stop(self) -> None:
        if self._proc and self._proc.poll() is None:
            self._proc.terminate()
