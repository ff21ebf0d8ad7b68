"""The REST service, assembled: settings, the app's objects, error mapping, the routers
(service.routes: studies, queries, store, pages, system) and the kernel warm-up.

Faults map to status codes a client can act on: bad input 4xx naming the field, a store
that cannot be read 409, the registry (database) unavailable 503 with Retry-After, too many
renders waiting 503. Status, list and ready run on threads of their own (deps.FastLane),
health on the event loop, so none of them waits behind store reads (the request thread
pool) or plots (their own processes, service.render); with PGT_STATUS_PORT they are also
served on a port and by a process of their own (service.status_listener).
"""

from __future__ import annotations

import asyncio
import logging
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.utils import get_openapi
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy.exc import SQLAlchemyError
from starlette.concurrency import run_in_threadpool

from worker.study import FieldError, parameter_table

from . import render
from .deps import (FIGURE_CACHE_CONTROL, AnsweredFigures, FastLane, StoreUnreadable, fresh_record, recent_record,
                   token_ok)
from .kernels import KernelWarmup
from .orchestrator import Orchestrator
from .registry import IdempotencyConflict, Registry
from .routes import compare, maps, pages, queries as query_routes, store, studies, system
from .settings import Settings

log = logging.getLogger("pgt.app")



def _safe_errors(errors: list[dict]) -> list[dict]:
    """Validation errors without the offending input: echoing it can fail JSON encoding
    (NaN, bytes) and turn a 422 into a 500, and it can be megabytes."""
    out = []
    for e in errors[:50]:
        item = {"loc": list(e.get("loc", ())), "msg": str(e.get("msg", ""))[:500], "type": e.get("type", "value_error")}
        out.append(item)
    return out


class BodyLimit:
    """ASGI middleware: requests with a body over `limit` bytes get 413 before the body is
    parsed (by the declared Content-Length, or while a chunked body streams in)."""

    def __init__(self, app, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    too_big = int(value) > self.limit
                except ValueError:
                    too_big = True
                if too_big:
                    return await self._reject(send)
        seen = 0
        sent = False

        async def counted():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise _TooLarge()
            return message

        async def tracking_send(message):
            nonlocal sent
            sent = True
            await send(message)

        try:
            await self.app(scope, counted, tracking_send)
        except _TooLarge:
            if not sent:
                await self._reject(send)

    async def _reject(self, send) -> None:
        body = b'{"detail":"request body too large"}'
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})


class _TooLarge(Exception):
    pass


class CachedFigures:
    """ASGI middleware: a figure asked for again (same path and query) while its study is
    unchanged is answered from memory before routing, validation and dependencies, in a
    fraction of the event loop's time (forty clients polling one cached PNG took the loop
    from status: p50 87 ms). The token is checked as the routes check it; anything else
    goes on to the app (deps.AnsweredFigures).

    What the event loop spends on a repeat, measured (cProfile of the loop, 40 clients on
    one cached PNG, bench/load.py): 43 % writing the 36 kB answers to the sockets, and a
    third of the repeats going through the whole app each second, when the study's record
    was older than RECENT_SECONDS until one thread had read it again. So:
    - one registry read (on the fast lane) answers every repeat waiting for a stale record;
    - the answer carries an ETag: a client that asks with If-None-Match gets 304, no body;
    - at most SLOTS repeats are written at once, the others wait their turn parked (at no
      cost to the loop), so that status, health and ready, which take no slot, wait behind
      at most SLOTS answers instead of one per client."""

    SLOTS = 4

    def __init__(self, app, settings: Settings, answered: AnsweredFigures, registry: Registry,
                 fast_lane: FastLane) -> None:
        self.app, self.settings, self.answered = app, settings, answered
        self.registry, self.fast_lane = registry, fast_lane
        self._loop: asyncio.AbstractEventLoop | None = None
        self._slots = asyncio.Semaphore(self.SLOTS)
        self._reads: dict[str, asyncio.Future] = {}

    def _bind(self) -> None:
        """The semaphore and the reads in flight belong to one loop (tests run several)."""
        loop = asyncio.get_running_loop()
        if loop is not self._loop:
            self._loop, self._slots, self._reads = loop, asyncio.Semaphore(self.SLOTS), {}

    async def _version(self, study_id: str) -> str | None:
        """The study's version as read within RECENT_SECONDS: one registry read for all the
        requests that need it at once; None when it cannot be read here (the app answers)."""
        rec = fresh_record(study_id)
        if rec is not None:
            return rec.version
        read = self._reads.get(study_id)
        if read is None:
            read = asyncio.ensure_future(self.fast_lane.run(recent_record, self.registry, study_id))
            self._reads[study_id] = read
            read.add_done_callback(lambda _: self._reads.pop(study_id, None))
        try:
            return (await asyncio.shield(read)).version
        except Exception:  # no such study, registry down: the routes' answers
            return None

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and scope["method"] == "GET" and scope["path"].startswith("/studies/"):
            hit = self.answered.lookup(scope["path"], scope.get("query_string", b""))
            if hit is not None:
                self._bind()
                study_id, version, headers, body, etag = hit
                auth = None
                matches = False
                for k, v in scope.get("headers", []):
                    if k == b"authorization":
                        auth = v.decode("latin-1")
                    elif k == b"if-none-match":
                        matches = v.strip() == b"*" or etag in (t.strip() for t in v.split(b","))
                if token_ok(self.settings, auth) and await self._version(study_id) == version:
                    async with self._slots:
                        if matches:
                            await send({"type": "http.response.start", "status": 304, "headers": [
                                (b"etag", etag), (b"cache-control", FIGURE_CACHE_CONTROL.encode())]})
                            await send({"type": "http.response.body", "body": b""})
                        else:
                            await send({"type": "http.response.start", "status": 200, "headers": headers})
                            await send({"type": "http.response.body", "body": body})
                    return
        await self.app(scope, receive, send)


def add_error_handlers(app: FastAPI) -> None:
    """The faults' status codes, on the service's app and on the status listener's (the same
    answers on both ports: a registry that is down is a 503 there too)."""

    @app.exception_handler(FieldError)
    async def field_error(request: Request, err: FieldError):
        """The one path from a FieldError (a spec, parameter, grid or integration error) to a
        422: every (field, message) it carries at its place (`err.location`: body.spec, query)."""
        detail = [{"loc": [*err.location, *field.replace("[", ".").replace("]", "").split(".")], "msg": msg,
                   "type": "value_error"} for field, msg in err.errors]
        return JSONResponse(status_code=422, content={"detail": detail})

    @app.exception_handler(RequestValidationError)
    async def validation_error(request: Request, err: RequestValidationError):
        return JSONResponse(status_code=422, content={"detail": _safe_errors(err.errors())})

    @app.exception_handler(RecursionError)
    async def too_deep(request: Request, err: RecursionError):
        # a body nested thousands deep (the JSON decoder recurses per level): the request's
        # fault, answered like any bad input, and the connection stays usable
        return JSONResponse(status_code=422, content={"detail": [
            {"loc": ["body"], "msg": "nested too deeply", "type": "value_error"}]})

    @app.exception_handler(SQLAlchemyError)
    async def registry_down(request: Request, err: SQLAlchemyError):
        log.warning("registry unavailable: %s", type(err).__name__)
        return JSONResponse(status_code=503, headers={"Retry-After": "5"},
                            content={"detail": "the job registry (database) is unavailable; retry later"})

    @app.exception_handler(IdempotencyConflict)
    async def idempotency_conflict(request: Request, err: IdempotencyConflict):
        return JSONResponse(status_code=409, content={"detail": str(err), "study": err.study_id})

    @app.exception_handler(render.Busy)
    async def busy(request: Request, err: render.Busy):
        return JSONResponse(status_code=503, headers={"Retry-After": "2"},
                            content={"detail": "too many plots are being rendered; retry shortly"})

    @app.exception_handler(StoreUnreadable)
    async def unreadable(request: Request, err: StoreUnreadable):
        return JSONResponse(status_code=409, content={
            "detail": f"the study's store cannot be read ({err}); check it with `pgt verify` and resume the "
                      "study (POST /studies/{id}/resume) to recompute damaged blocks"})


def create_app(settings: Settings | None = None, *, start_orchestrator: bool = True,
               warm_kernels: bool = True) -> FastAPI:
    settings = settings or Settings.from_env()
    settings.data_root.mkdir(parents=True, exist_ok=True)
    settings.export_store_options()  # before the plot processes and the cluster start
    registry = Registry(settings.database_url)
    orchestrator = Orchestrator(registry, settings)
    renderer = render.Renderer(settings.plot_processes, settings.plot_queue)
    fast_lane = FastLane()
    answered = AnsweredFigures()
    kernels = KernelWarmup(on_done=orchestrator.gate.set, record=settings.data_root / "kernel-compiles.json")

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        if warm_kernels and start_orchestrator:
            orchestrator.gate.clear()  # opened by the warm-up when it ends, failed or not
            kernels.start()
        if start_orchestrator:
            orchestrator.start()
        renderer.warm()
        yield
        kernels.stop()
        # SIGTERM (docker stop, systemd) ends up here: drain, re-queue, then close the cluster
        await run_in_threadpool(orchestrator.stop)
        renderer.close()
        fast_lane.close()

    app = FastAPI(title="pgt-study", version="0.1.0", lifespan=lifespan, docs_url=None, redoc_url=None,
                  description="Parameter-state studies of planetary gear train dynamics: bifurcation diagrams, "
                              "basins of attraction, DSR. The browser page is at `/`.")
    app.state.registry, app.state.orchestrator, app.state.settings = registry, orchestrator, settings
    app.state.renderer, app.state.kernels, app.state.start_orchestrator = renderer, kernels, start_orchestrator
    app.state.fast_lane, app.state.answered = fast_lane, answered
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)
    app.add_middleware(CachedFigures, settings=settings, answered=answered, registry=registry, fast_lane=fast_lane)  # outermost: before the body limit

    add_error_handlers(app)
    for router in (system.router, studies.router, query_routes.router, maps.router, compare.router, store.router,
                   pages.router):
        app.include_router(router)
    app.mount("/static/app", StaticFiles(directory=pages.WEB), name="web")
    app.mount("/static/swagger", StaticFiles(directory=_swagger_assets()), name="swagger")
    app.openapi = lambda: _openapi(app)  # type: ignore[method-assign]
    return app


def _swagger_assets() -> str:
    import swagger_ui_bundle

    return str(swagger_ui_bundle.swagger_ui_path)


def _openapi(app: FastAPI) -> dict:
    """The schema, with the model's parameter table in the description of `params`."""
    if app.openapi_schema:
        return app.openapi_schema
    schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
    rows = "\n".join(f"| `{p['name']}` | {p['kind']} | {p['default']} | {p['range'] or ''} |"
                      for p in parameter_table())
    table = "\n\n| parameter | kind | default (Table 1) | range |\n|---|---|---|---|\n" + rows
    spec = schema.get("components", {}).get("schemas", {}).get("StudySpec")
    if spec and "params" in spec.get("properties", {}):
        spec["properties"]["params"]["description"] = spec["properties"]["params"].get("description", "") + table
    app.openapi_schema = schema
    return schema
