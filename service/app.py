"""The REST service: study submission and lifecycle, queries, and the stores over HTTP.

Faults map to status codes a client can act on: bad input 4xx naming the field, a store
that cannot be read 409, the registry (database) unavailable 503 with Retry-After, too many
renders waiting 503. Status, list and health run on the request thread pool and never wait
behind plots, which render in their own processes (service.render).
"""

from __future__ import annotations

import asyncio
import hmac
import logging
import math
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from fastapi import Depends, FastAPI, Header, HTTPException, Query, Request, Response
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy.exc import SQLAlchemyError
from starlette.concurrency import run_in_threadpool

from api.spec import StudySpec
from worker import queries
from worker.store import StudyStore
from worker.study import SpecError, Study

from . import limits, render
from .orchestrator import Orchestrator
from .registry import CANCELLED, DONE, FAILED, QUEUED, RUNNING, STATES, IdempotencyConflict, Registry
from .settings import Settings

log = logging.getLogger("pgt.app")

Format = Annotated[str, Query(pattern="^(json|png)$", description="json or png")]
Finite = Annotated[float, Query(allow_inf_nan=False, ge=-1e6, le=1e6)]
OptFinite = Annotated[float | None, Query(allow_inf_nan=False, ge=-1e6, le=1e6)]


class Submission(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    spec: StudySpec
    priority: int = Field(default=0, ge=-1000, le=1000)


class StoreUnreadable(Exception):
    """A store whose chunks cannot be decoded (truncated, overwritten): a 409, not a 500."""


def _clean(value: Any) -> Any:
    """JSON-safe: NaN/inf -> None, numpy -> Python."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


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


def create_app(settings: Settings | None = None, *, start_orchestrator: bool = True) -> FastAPI:
    settings = settings or Settings.from_env()
    settings.data_root.mkdir(parents=True, exist_ok=True)
    settings.export_store_options()  # before the plot processes and the cluster start
    registry = Registry(settings.database_url)
    orchestrator = Orchestrator(registry, settings)
    renderer = render.Renderer(settings.plot_processes, settings.plot_queue)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        if start_orchestrator:
            orchestrator.start()
        yield
        # SIGTERM (docker stop, systemd) ends up here: drain, re-queue, then close the cluster
        await run_in_threadpool(orchestrator.stop)
        renderer.close()

    app = FastAPI(title="pgt-study", version="0.1.0", lifespan=lifespan,
                  description="Parameter-state studies of planetary gear train dynamics")
    app.state.registry, app.state.orchestrator, app.state.settings = registry, orchestrator, settings
    app.state.renderer = renderer
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)

    def token_ok(authorization: str | None) -> bool:
        if not settings.api_token:
            return True
        # constant time: the comparison must not tell how much of a guess was right
        return authorization is not None and hmac.compare_digest(authorization.encode(),
                                                                 f"Bearer {settings.api_token}".encode())

    def authorised(authorization: Annotated[str | None, Header()] = None) -> None:
        if not token_ok(authorization):
            raise HTTPException(status_code=401, detail="missing or wrong bearer token",
                                headers={"WWW-Authenticate": 'Bearer realm="pgt-study"'})

    Auth = Depends(authorised)

    def record_or_404(study_id: str):
        rec = registry.get(study_id)
        if rec is None:
            raise HTTPException(status_code=404, detail=f"no study {study_id}")
        return rec

    def store_of(study_id: str) -> str:
        """The study's store URL (a local path or an object-store URL; the read paths get
        the storage options from fsspec's defaults, see Settings.export_store_options)."""
        record_or_404(study_id)
        store = settings.store(study_id)
        if not store.exists():
            raise HTTPException(status_code=409, detail="the study has no results yet")
        return store.url

    def reading(fn, *args):
        """Run a store read; a store that cannot be decoded is the study's problem (409)."""
        try:
            return fn(*args)
        except (HTTPException, SQLAlchemyError, KeyError):
            raise
        except Exception as err:
            log.warning("store read failed: %s: %s", type(err).__name__, err)
            raise StoreUnreadable(f"{type(err).__name__}: {err}") from err

    @app.exception_handler(SpecError)
    async def spec_error(request: Request, err: SpecError):
        loc = ["body", "spec", *err.field.replace("[", ".").replace("]", "").split(".")]
        return JSONResponse(status_code=422, content={"detail": [{"loc": loc, "msg": str(err), "type": "value_error"}]})

    @app.exception_handler(RequestValidationError)
    async def validation_error(request: Request, err: RequestValidationError):
        return JSONResponse(status_code=422, content={"detail": _safe_errors(err.errors())})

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

    @app.get("/health", tags=["service"])
    async def health() -> dict:
        return {"status": "ok"}

    @app.get("/ready", tags=["service"])
    async def ready(request: Request, authorization: Annotated[str | None, Header()] = None) -> JSONResponse:
        """Ready when the scheduler is connected and the database answers, checked within
        ~3 s; the dashboard link only for authenticated callers (the dashboard has no auth)."""
        scheduler = orchestrator.scheduler_ok or not start_orchestrator
        try:
            await asyncio.wait_for(run_in_threadpool(registry.ping), timeout=3)
            database, db_error = True, None
        except Exception as err:  # timeout or a driver error: either way not ready
            database, db_error = False, type(err).__name__
        ok = scheduler and database
        body: dict = {"ready": ok, "scheduler": scheduler, "database": database}
        if not scheduler and orchestrator.scheduler_error:
            body["scheduler_error"] = orchestrator.scheduler_error
        if db_error:
            body["database_error"] = db_error
        loopback = request.client is not None and request.client.host in ("127.0.0.1", "::1")
        if settings.api_token and token_ok(authorization) or not settings.api_token and loopback:
            body["dashboard"] = orchestrator.dashboard_link
        return JSONResponse(status_code=200 if ok else 503, content=body)

    @app.post("/studies", status_code=202, tags=["studies"], dependencies=[Auth])
    def submit(body: Submission, response: Response,
               idempotency_key: Annotated[str | None, Header(max_length=200)] = None) -> dict:
        study = Study.from_spec(body.spec)  # model-level validation -> 422 via SpecError
        limits.check(study, settings)
        rec, created = registry.create(body.spec.model_dump(), cells_total=study.spec.n_cells,
                                       blocks_total=len(study.blocks()), priority=body.priority,
                                       key=idempotency_key)
        response.headers["Location"] = f"/studies/{rec.id}"
        if not created:
            response.status_code = 200
        return rec.as_dict()

    @app.get("/studies", tags=["studies"], dependencies=[Auth])
    def list_studies(state: Annotated[str | None, Query(pattern="^(" + "|".join(STATES) + ")$")] = None,
                     offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
                     limit: Annotated[int, Query(ge=1, le=500)] = 50) -> dict:
        rows, total = registry.list(state, offset, limit)
        return {"total": total, "offset": offset, "limit": limit, "items": [r.as_dict() for r in rows]}

    @app.get("/studies/{study_id}", tags=["studies"], dependencies=[Auth])
    def status(study_id: str) -> dict:
        return record_or_404(study_id).as_dict()

    @app.post("/studies/{study_id}/cancel", status_code=202, tags=["studies"], dependencies=[Auth])
    def cancel(study_id: str) -> dict:
        rec = record_or_404(study_id)
        if rec.state == QUEUED:
            return registry.transition(study_id, CANCELLED, error="cancelled before start").as_dict()
        if rec.state == RUNNING:
            registry.update(study_id, cancel_requested=True)
            return record_or_404(study_id).as_dict()
        raise HTTPException(status_code=409, detail=f"a {rec.state} study cannot be cancelled")

    @app.post("/studies/{study_id}/resume", status_code=202, tags=["studies"], dependencies=[Auth])
    def resume(study_id: str) -> dict:
        """A failed or cancelled study goes back to the queue; it continues from its store
        (finished blocks verified and kept, damaged ones recomputed)."""
        rec = record_or_404(study_id)
        if rec.state == DONE:
            store = settings.store(study_id)
            if store.exists() and store.verify(deep=True).clean:
                raise HTTPException(status_code=409, detail="the study is done and its store verifies clean")
        elif rec.state not in (FAILED, CANCELLED):
            raise HTTPException(status_code=409, detail=f"a {rec.state} study cannot be resumed")
        return registry.transition(study_id, QUEUED, error=None, cancel_requested=False, finished_at=None,
                                   runs=0).as_dict()

    @app.delete("/studies/{study_id}", status_code=204, tags=["studies"], dependencies=[Auth])
    def delete(study_id: str) -> Response:
        rec = record_or_404(study_id)
        if rec.state == RUNNING or study_id in orchestrator.running():
            raise HTTPException(status_code=409, detail="cancel the study before deleting it")
        orchestrator.delete_store(study_id)
        registry.delete(study_id)
        return Response(status_code=204)

    # -- queries --------------------------------------------------------------------------
    def png(data: bytes) -> Response:
        return Response(content=data, media_type="image/png")

    async def rendered(study_id: str, cache: tuple | None, fn, *args) -> Any:
        """Run `fn` in the render processes; with `cache` (what identifies the plot within
        the study), the PNG is cached per study version."""
        rec = await run_in_threadpool(record_or_404, study_id)
        key = (study_id, rec.version, *cache) if cache is not None else None
        try:
            return await renderer.run(key, fn, *args)
        except render.RenderFailed as err:
            log.warning("render %s failed: %s", fn.__name__, err)
            raise StoreUnreadable(str(err)) from err

    @app.get("/studies/{study_id}/basin", tags=["queries"], dependencies=[Auth])
    async def basin(study_id: str, value: Finite, format: Format = "json"):
        store = await run_in_threadpool(store_of, study_id)
        if format == "png":
            spec = (await run_in_threadpool(record_or_404, study_id)).spec
            return png(await rendered(study_id, ("basin", value), render.basin_png, store, value,
                                      spec["grid"]["x"]["coord"] + "1", spec["grid"]["y"]["coord"] + "1"))
        labels = await run_in_threadpool(reading, queries.basin, store, value)
        return _clean({"scan": float(labels.scan), "x": labels.x.values, "y": labels.y.values,
                       "labels": labels.values, "catalogue": labels.attrs["catalogue"]})

    @app.get("/studies/{study_id}/bifurcation", tags=["queries"], dependencies=[Auth])
    async def bifurcation(study_id: str, coord: Annotated[str, Query(max_length=16)] = "x_s1",
                          x: OptFinite = None, y: OptFinite = None, format: Format = "json"):
        store = await run_in_threadpool(store_of, study_id)
        try:
            points = await run_in_threadpool(reading, lambda: queries.bifurcation(store, coord, x, y).load())
        except KeyError:
            raise HTTPException(status_code=422, detail=[{"loc": ["query", "coord"], "msg": f"{coord} is not stored",
                                                          "type": "value_error"}]) from None
        if format == "png":
            scan_name = (await run_in_threadpool(record_or_404, study_id)).spec["scan"]["name"]
            return png(await rendered(study_id, ("bifurcation", coord, x, y), render.bifurcation_png, store, coord, x, y, scan_name))
        return _clean({"scan": points.scan.values, "dims": list(points.dims), "points": points.values})

    @app.get("/studies/{study_id}/dsr", tags=["queries"], dependencies=[Auth])
    async def dsr(study_id: str, format: Format = "json"):
        store = await run_in_threadpool(store_of, study_id)
        if format == "png":
            scan_name = (await run_in_threadpool(record_or_404, study_id)).spec["scan"]["name"]
            return png(await rendered(study_id, ("dsr",), render.dsr_png, store, scan_name))

        def curve():
            ds = queries.open_study(store)
            mean = ds.dsr.mean(dim=("x", "y")).values
            branches = {}
            if "attractor_branch" in ds:
                c = queries.dsr_curve(ds)
                branches = {int(b): c.sel(branch=b).values for b in c.branch.values}
            return {"scan": ds.scan.values, "mean_dsr": mean, "branches": branches}

        return _clean(await run_in_threadpool(reading, curve))

    @app.get("/studies/{study_id}/attractors", tags=["queries"], dependencies=[Auth])
    def attractors(study_id: str, value: Finite) -> dict:
        def read():
            ds = queries.open_study(store_of(study_id))
            k = int(np.abs(ds.scan.values - value).argmin())
            return {"scan": float(ds.scan.values[k]), "attractors": queries.catalogue(ds, k).to_dict("records")}
        return _clean(reading(read))

    @app.get("/studies/{study_id}/events", tags=["queries"], dependencies=[Auth])
    def events(study_id: str) -> dict:
        store = store_of(study_id)
        return _clean({"events": reading(lambda: queries.events(store).to_dict("records"))})

    @app.get("/studies/{study_id}/trajectory", tags=["queries"], dependencies=[Auth])
    async def trajectory(study_id: str, scan: Finite, x: Finite, y: Finite,
                         periods: Annotated[int, Query(ge=1, le=256)] = 8, format: Format = "json"):
        rec = await run_in_threadpool(record_or_404, study_id)
        steps = limits.trajectory_steps(rec.spec, periods)
        if steps > settings.max_trajectory_steps:
            raise HTTPException(status_code=422, detail=[{
                "loc": ["query", "periods"], "type": "value_error",
                "msg": f"periods x steps_per_period = {steps}; at most {settings.max_trajectory_steps} "
                       "(PGT_MAX_TRAJECTORY_STEPS)"}])
        if format == "png":
            return png(await rendered(study_id, ("trajectory", scan, x, y, periods), render.trajectory, rec.spec, scan, x, y, periods, True))
        return _clean(await rendered(study_id, None, render.trajectory, rec.spec, scan, x, y, periods, False))

    # -- the store over HTTP, read-only ------------------------------------------------------
    @app.get("/studies/{study_id}/zarr/{path:path}", tags=["store"], dependencies=[Auth])
    def zarr_file(study_id: str, path: str) -> Response:
        url = store_of(study_id)
        if not settings.local_stores:  # an object store: relayed, keys confined by read_key
            try:
                data = settings.store(study_id).read_key(path)
            except (FileNotFoundError, IsADirectoryError):
                raise HTTPException(status_code=404, detail="not in the store") from None
            return Response(content=data, media_type="application/octet-stream")
        root = Path(url).resolve()
        target = (root / path).resolve()
        if root not in target.parents and target != root or not target.is_file():
            raise HTTPException(status_code=404, detail="not in the store")
        return FileResponse(target, media_type="application/octet-stream")

    return app
