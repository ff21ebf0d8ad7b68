"""A child process that ends when the process that started it dies, however it dies.

A SIGKILL of the service (OOM killer, `kill -9`, a supervisor that kills only the main
PID) runs none of its clean-up: its render processes and its kernel warm-up used to be left
running, holding memory and (the render pool) multiprocessing's resource tracker, one set per
crash. Each of them watches its parent's PID from a daemon thread instead: once the parent
is gone the child is re-parented (getppid() changes) and exits at once. A thread rather
than prctl(PR_SET_PDEATHSIG): that signal follows the *thread* that forked the child, so a
pool grown from a short-lived thread would kill its processes while the service lives.
"""

from __future__ import annotations

import os
import threading

ENV = "PGT_PARENT_PID"  # a child started with this variable watches that PID (`watch_from_env`)
INTERVAL = 0.5  # seconds between looks: how long an orphan outlives its parent


def watch_parent(parent: int, interval: float = INTERVAL) -> threading.Thread:
    """Exit this process (status 1, no clean-up: the parent that would want it is gone) once
    `parent` is no longer its parent. Returns the watching (daemon) thread."""

    def watch() -> None:
        event = threading.Event()
        while os.getppid() == parent:
            event.wait(interval)
        os._exit(1)

    thread = threading.Thread(target=watch, name="pgt-lifeline", daemon=True)
    thread.start()
    return thread


def watch_from_env() -> threading.Thread | None:
    """`watch_parent` of the PID in PGT_PARENT_PID, when set (and still this process's parent)."""
    value = os.environ.get(ENV, "")
    if not value.isdigit():
        return None
    return watch_parent(int(value))
