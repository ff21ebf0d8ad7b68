"""The status listener's copy of what only the service knows (service.status_listener): the
kernels' compilation and the scheduler as the orchestrator saw it, rebuilt from what the
service sends, read as the routes read them. No processes: the listener itself is tested with
a real service in tests/ops (test_overnight, test_deployment)."""

from __future__ import annotations

import pickle
import time
from types import SimpleNamespace

from service.kernels import KernelState, KernelWarmup
from service.status_listener import SchedulerSeen, live_state


def test_a_compiling_warmup_reads_the_same_in_the_listener():
    warmup = KernelWarmup()
    warmup.state, warmup.step, warmup.step_name = "compiling", 2, "evaluate (fixed)"
    warmup._started = time.monotonic() - 42.0  # CLOCK_MONOTONIC: the same clock in both processes
    copy = KernelState.from_snapshot(pickle.loads(pickle.dumps(warmup.snapshot())))  # as through the pipe
    there, here = copy.as_dict(), warmup.as_dict()
    assert copy.compiling and abs(there.pop("elapsed_seconds") - here.pop("elapsed_seconds")) <= 0.1  # read apart
    assert there == here and 41.9 <= copy.as_dict()["elapsed_seconds"] <= 60
    warmup.state, warmup.seconds = "ready", 50.0
    assert KernelState.from_snapshot(warmup.snapshot()).as_dict() == warmup.as_dict()


def test_the_scheduler_state_ready_reads_is_sent_whole():
    orchestrator = SimpleNamespace(scheduler_ok=False, scheduler_error="OSError: gone", dashboard_link=None)
    app = SimpleNamespace(state=SimpleNamespace(orchestrator=orchestrator, kernels=KernelWarmup()))
    seen = SchedulerSeen(live_state(app))
    assert (seen.scheduler_ok, seen.scheduler_error, seen.dashboard_link) == (False, "OSError: gone", None)
    orchestrator.scheduler_ok, orchestrator.scheduler_error = True, None
    orchestrator.dashboard_link = "http://127.0.0.1:8787/status"
    seen = SchedulerSeen(live_state(app))
    assert (seen.scheduler_ok, seen.scheduler_error, seen.dashboard_link) == (True, None, "http://127.0.0.1:8787/status")
