"""What a campaign is doing: its phases in the order they run, each with its own progress,
rate and ETA (docs/campaign.md, "Phases and progress").

* integrating: the blocks, in cells (finished blocks' cells plus what the running blocks
  report from their slices, StoreProgress.write_live);
* labelling: the attractors of every scan chunk (one step a chunk), then the linking along
  the scan and the tables (one step);
* sealing: the checksums of what the labelling wrote (one step);
* continuation: the orbit continuation's branches, period-doubling switches and curves (one
  step each; the total grows as the branches find bifurcations); only when the spec asks.
  The running step's own progress is its `step`: the points the branch or curve has so far
  (of its max_points) and where its parameter is now (orbit_continuation.compute).

A phase's rate is measured, never guessed: units done per second over the last WINDOW
seconds (from the oldest sample of the window to now, so a stalled phase's rate falls and its
ETA grows instead of freezing); when nothing moved within the window, the phase's average
since it started. Before its first unit the rate, and the ETA, are unknown (None, shown "-").
"""

from __future__ import annotations

import os
import time
from collections import deque
from dataclasses import dataclass, field

INTEGRATING, LABELLING, SEALING, CONTINUATION = "integrating", "labelling", "sealing", "continuation"
WINDOW = 60.0  # seconds of samples a rate is measured over
# a running phase is reported at least this often, moving or not (PGT_PROGRESS_SECONDS)
EMIT_SECONDS = float(os.environ.get("PGT_PROGRESS_SECONDS", "2"))


@dataclass
class Phase:
    name: str
    unit: str
    total: int
    done: int = 0
    state: str = "pending"  # pending | running | done
    started: float | None = None  # time.monotonic()
    base: int = 0  # done when this run started it (a resume): not part of the rate
    samples: deque = field(default_factory=deque)  # (monotonic time, done)
    step: dict | None = None  # the running step's own progress, where the phase reports one

    def start(self, done: int = 0, total: int | None = None, t: float | None = None) -> None:
        t = time.monotonic() if t is None else t
        self.state, self.started = "running", t
        self.done = self.base = done
        self.total = self.total if total is None else total
        self.samples = deque([(t, done)])

    def advance(self, done: int, total: int | None = None, t: float | None = None) -> None:
        """`done` units so far (never less than before: a block recomputed after a lost worker
        starts again from 0, and its high-water mark stands until it passes it)."""
        t = time.monotonic() if t is None else t
        if total is not None:
            self.total = max(total, done)
        if done > self.done:
            self.done = done
            self.samples.append((t, done))
        while len(self.samples) >= 2 and self.samples[1][0] <= t - WINDOW:
            self.samples.popleft()  # one sample at or before the window's start is kept

    def finish(self) -> None:
        self.state, self.done = "done", max(self.done, self.total)
        self.total = self.done
        self.step = None

    def rate(self, t: float | None = None) -> float | None:
        if self.state != "running" or self.started is None or not self.samples:
            return None
        t = time.monotonic() if t is None else t
        t0, d0 = self.samples[0]
        if self.done > d0 and t > t0:
            return (self.done - d0) / (t - t0)
        if self.done > self.base and t > self.started:
            return (self.done - self.base) / (t - self.started)
        return None

    def eta(self, t: float | None = None) -> float | None:
        if self.state == "done":
            return 0.0
        rate = self.rate(t)
        return None if not rate else max(self.total - self.done, 0) / rate

    def as_dict(self, t: float) -> dict:
        rate, eta = self.rate(t), self.eta(t)
        out = {"name": self.name, "state": self.state, "done": self.done, "total": self.total, "unit": self.unit,
               "rate": None if rate is None else round(rate, 4), "eta_seconds": None if eta is None else round(eta, 1)}
        if self.step is not None and self.state == "running":
            out["step"] = dict(self.step)
        return out


class Activity:
    """A campaign's phases; `as_dict` is what the registry keeps (StudyRecord.activity)."""

    def __init__(self, cells_total: int, labelling_steps: int, continuation: bool) -> None:
        self.phases = {INTEGRATING: Phase(INTEGRATING, "cells", cells_total),
                       LABELLING: Phase(LABELLING, "steps", labelling_steps),
                       SEALING: Phase(SEALING, "steps", 1)}
        if continuation:
            self.phases[CONTINUATION] = Phase(CONTINUATION, "steps", 1)

    def __getitem__(self, name: str) -> Phase:
        return self.phases[name]

    def enter(self, name: str, done: int = 0, total: int | None = None) -> Phase:
        """Start phase `name`; every phase before it is done (a resume skips finished ones)."""
        for other in self.phases.values():
            if other.name == name:
                break
            if other.state != "done":
                other.finish()
        phase = self.phases[name]
        phase.start(done, total)
        return phase

    def finish(self) -> None:
        for phase in self.phases.values():
            phase.finish()

    @property
    def current(self) -> Phase | None:
        return next((p for p in self.phases.values() if p.state == "running"), None)

    def as_dict(self) -> dict:
        t = time.monotonic()
        current = self.current
        return {"phase": current.name if current else None, "at": round(time.time(), 3),
                "phases": [p.as_dict(t) for p in self.phases.values()]}
