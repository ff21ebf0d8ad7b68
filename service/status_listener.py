"""The status listener: status, list, health and ready on a port of their own
(PGT_STATUS_PORT), served by a process of its own, for monitors and operators (like a
management port).

Why a port: on the service's port every request passes through one event loop, first come
first served. Forty clients looping on one cached figure keep ~40 requests ahead of any status
request at every pass it takes through the loop (parse, routing, the registry read's
hand-back, the answer: ~0.5 ms a request on this machine, uvicorn's own parsing and writes).
Why a process: a listener on a thread of the service (its own event loop, as before) waited
for no figure, but for the GIL, which a loop answering ~650 requests a second hands over at
the switch interval only. On a quiet machine the project's CI measured status p99 188.7 ms
under the cached figure against an idle p99 of 8.2 ms (23x; If-None-Match 113 ms, 13.8x;
bench/load.py, 2026-12-21). In a process of its own status waits for neither: what is left is
the CPU, which on 2 cores it shares with the service, the clients and the monitors. Measured
here the same evening on the 2 shared cores at load average 4-19 (other jobs): idle p99
15-24 ms, under the cached figure 50-113 ms (3.3-4.6x), If-None-Match 55-94 ms (3.0-4.6x),
~500 samples a phase; a machine that busy answers 250-400 figures a second, and the thread
gave 2.2x there too: the quiet-machine case is CI's (docs/performance.md, "Status under load").

The same answers: the listener runs the service's own routes (service.routes.studies and
.system) with the same Settings (registry, token, data root) and reads the registry itself;
progress, ETA, lease and state are there (the orchestrator writes them at every renewal).
What only the service knows (the kernels' compilation, the scheduler as the orchestrator last
saw it, the dashboard link) it sends over a pipe whenever it changes (PUSH_SECONDS).
Everything but those four reads is 404 here, so that nothing expensive can queue on this
port. The listener ends with the service however it ends: it watches the service's PID
(worker/run/lifeline.py) and exits at the end of its pipe; the service starts it again if it
ends first (`Listener`). Spawned, not forked: none of the
service's threads, locks or cluster come with it; its cost is an interpreter with the
routes' imports (~270 MB resident).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import re
import signal
import socket
import threading
from multiprocessing.connection import Connection
from typing import Any

import uvicorn

from worker.run import lifeline

from .settings import Settings

log = logging.getLogger("pgt.status")

STATUS_PATHS = re.compile(r"^/(health|ready|studies(/[^/]+)?)/?$")
# how often the service looks whether what only it knows (the kernels' compilation, the
# scheduler's state) has changed, and sends it to the listener when it has: the listener's
# /ready and "compiling kernels" phase are at most this much behind the service's
PUSH_SECONDS = 0.2
# a listener that ended is started again after these seconds (the last repeats): at once
# after a single crash, slower if it keeps crashing (each start costs an interpreter, ~3 s)
RESTART_DELAYS = (0.0, 1.0, 5.0, 30.0)
# how a listener that was stopped on purpose ends, which is not undone: at the end of its pipe
# (0), or by SIGTERM / SIGINT (the service's own shutdown signals its process group first)
STOPPED = (0, -signal.SIGTERM, -signal.SIGINT)


class StatusOnly:
    """ASGI: GET/HEAD of status, list, health and ready pass to the app; the rest is 404."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and not (scope["method"] in ("GET", "HEAD") and STATUS_PATHS.match(scope["path"])):
            body = b'{"detail":"the status listener answers GET /health, /ready, /studies and /studies/{id} only"}'
            await send({"type": "http.response.start", "status": 404,
                        "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
            await send({"type": "http.response.body", "body": body})
            return
        await self.app(scope, receive, send)


def live_state(app: Any) -> dict:
    """What status and ready show that is in no registry: the service's own state (the kernels'
    compilation, the scheduler as the orchestrator last saw it). Everything else the listener
    reads from the registry itself (progress, ETA, lease: the orchestrator writes them there)."""
    orchestrator = app.state.orchestrator
    return {"kernels": app.state.kernels.snapshot(), "scheduler_ok": bool(orchestrator.scheduler_ok),
            "scheduler_error": orchestrator.scheduler_error, "dashboard": orchestrator.dashboard_link}


class SchedulerSeen:
    """What /ready reads of the orchestrator, as the service last sent it (service.routes.system)."""

    def __init__(self, live: dict) -> None:
        self.scheduler_ok: bool = live["scheduler_ok"]
        self.scheduler_error: str | None = live["scheduler_error"]
        self.dashboard_link: str | None = live["dashboard"]


def _apply(app: Any, live: dict) -> None:
    from .kernels import KernelState

    # whole objects swapped: a request reads one state or the next, never half of each
    app.state.kernels = KernelState.from_snapshot(live["kernels"])
    app.state.orchestrator = SchedulerSeen(live)


def _follow(app: Any, updates: Connection) -> None:
    while True:
        try:
            live = updates.recv()
        except (EOFError, OSError):  # the service closed its end or died: its listener goes with it
            os._exit(0)
        _apply(app, live)


def serve(settings: Settings, sock: socket.socket, updates: Connection, parent: int, start_orchestrator: bool,
          live: dict) -> None:
    """The listener process: the service's status, list, health and ready routes (the same
    code, settings, registry and auth) on `sock`, until the service ends, however it ends."""
    lifeline.watch_parent(parent)  # a SIGKILLed service leaves no listener behind
    from fastapi import FastAPI

    from .app import add_error_handlers
    from .deps import FastLane
    from .registry import Registry
    from .routes import studies, system

    app = FastAPI(title="pgt-study status", docs_url=None, redoc_url=None, openapi_url=None)
    app.state.settings, app.state.registry = settings, Registry(settings.database_url)
    app.state.fast_lane, app.state.start_orchestrator = FastLane(), start_orchestrator
    _apply(app, live)
    add_error_handlers(app)
    app.include_router(system.router)
    app.include_router(studies.router)
    threading.Thread(target=_follow, args=(app, updates), name="pgt-status-updates", daemon=True).start()
    server = uvicorn.Server(uvicorn.Config(StatusOnly(app), lifespan="off", log_level="warning"))
    server.run(sockets=[sock])


class Listener:
    """The listener process, seen from the service: it is started again when it dies while
    the service runs (a crash, an OOM kill, a SIGKILL), after RESTART_DELAYS; one stopped on
    purpose (STOPPED) stays stopped. The
    service keeps the listening socket open (and never accepts on it), so that requests that
    come while no listener runs wait in the backlog instead of being refused, and the port
    cannot be taken by anyone else meanwhile."""

    def __init__(self, spawn: Any, sock: socket.socket) -> None:
        self._spawn, self._sock = spawn, sock
        self.process, self._updates = spawn(sock)
        self.restarts = 0
        self._stop = threading.Event()

    @property
    def pid(self) -> int | None:
        return self.process.pid

    def push(self, app: Any, last: dict | None) -> None:
        """Send the service's own state each time it changes, and start the listener again
        when it has ended (a thread of the service)."""
        while not self._stop.wait(PUSH_SECONDS):
            if not self.process.is_alive():
                if self.process.exitcode in STOPPED or not self._restart():
                    return
                last = None  # the new listener starts from the state it was given
            live = live_state(app)
            if live == last:
                continue
            try:
                self._updates.send(live)
            except OSError:  # it ended between the look and the send: the next look restarts it
                continue
            last = live

    def _restart(self) -> bool:
        delay = RESTART_DELAYS[min(self.restarts, len(RESTART_DELAYS) - 1)]
        log.warning("the status listener (pid %s) has ended (exit code %s): starting it again in %.0f s",
                    self.pid, self.process.exitcode, delay)
        if self._stop.wait(delay):
            return False
        self._updates.close()
        self.process, self._updates = self._spawn(self._sock)
        self.restarts += 1
        return True

    def close(self) -> None:
        self._stop.set()
        self._updates.close()  # the listener reads EOF and exits
        self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.terminate()
        self._sock.close()


def start(app: Any, host: str, port: int) -> Listener:
    """Serve `app`'s status reads on host:port from a process of its own (spawned: none of the
    service's threads, locks or cluster inherited). The port is bound here, before the
    service starts: a busy port fails the start, and a request that comes before the
    listener's interpreter is up waits in the backlog instead of being refused."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.create_server((host, port), family=family, backlog=2048)
    ctx = multiprocessing.get_context("spawn")

    def spawn(sock: socket.socket) -> tuple[Any, Connection]:
        theirs, ours = ctx.Pipe(duplex=False)
        process = ctx.Process(target=serve, name="pgt-status-listener", daemon=True,
                              args=(app.state.settings, sock, theirs, os.getpid(), bool(app.state.start_orchestrator),
                                    live_state(app)))
        process.start()
        theirs.close()
        return process, ours

    listener = Listener(spawn, sock)
    threading.Thread(target=listener.push, args=(app, None), name="pgt-status-push", daemon=True).start()
    return listener
