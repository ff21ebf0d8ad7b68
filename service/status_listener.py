"""The status listener: status, list, health and ready on a port of their own
(PGT_STATUS_PORT), served by an event loop on a thread of its own, for monitors and
operators (like a management port).

Why: on the service's port every request passes through one event loop, first come first
served. Forty clients looping on one cached figure keep ~40 requests ahead of any status
request, at every pass it takes through the loop (parse, routing, the registry read's
hand-back, the answer): status p50 13-15 ms and p99 ~100 ms against an idle p99 of 11 ms
(bench/load.py, cProfile of the loop: what is left is uvicorn's own parsing and socket
writes, ~0.5 ms a request on this machine). Here status waits for no figure: only for the
GIL, which the main loop hands over within the switch interval (service.__main__ sets it
to 1 ms). The same app answers (the same registry, fast lane and auth); everything but
those four reads is 404 here, so that nothing expensive can queue on this port either.
"""

from __future__ import annotations

import re
import threading

import uvicorn

STATUS_PATHS = re.compile(r"^/(health|ready|studies(/[^/]+)?)/?$")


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


def start(app, host: str, port: int) -> uvicorn.Server:
    """Serve `app`'s status reads on host:port from a daemon thread (its own event loop; the
    app's lifespan stays with the main server). Returns the server (`should_exit` stops it)."""
    server = uvicorn.Server(uvicorn.Config(StatusOnly(app), host=host, port=port, lifespan="off",
                                           log_level="warning"))
    threading.Thread(target=server.run, name="pgt-status-listener", daemon=True).start()
    return server
