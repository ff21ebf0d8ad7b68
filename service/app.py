"""The REST service: study submission and lifecycle, queries, and the stores over HTTP."""

from __future__ import annotations

import math
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from fastapi import Depends, FastAPI, Header, HTTPException, Query, Request, Response
from fastapi.responses import FileResponse, JSONResponse
from pydantic import BaseModel, Field

from api.spec import StudySpec
from worker import queries
from worker.study import SpecError, Study

from . import plots
from .orchestrator import Orchestrator
from .registry import RUNNING, STATES, Registry
from .settings import Settings


Format = Annotated[str, Query(pattern="^(json|png)$", description="json or png")]


class Submission(BaseModel):
    spec: StudySpec
    priority: int = Field(default=0, ge=-1000, le=1000)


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


def create_app(settings: Settings | None = None, *, start_orchestrator: bool = True) -> FastAPI:
    settings = settings or Settings.from_env()
    settings.data_root.mkdir(parents=True, exist_ok=True)
    registry = Registry(settings.database_url)
    orchestrator = Orchestrator(registry, settings)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        if start_orchestrator:
            orchestrator.start()
        yield
        orchestrator.stop()

    app = FastAPI(title="pgt-study", version="0.1.0", lifespan=lifespan,
                  description="Parameter-state studies of planetary gear train dynamics")
    app.state.registry, app.state.orchestrator, app.state.settings = registry, orchestrator, settings

    def authorised(authorization: Annotated[str | None, Header()] = None) -> None:
        if settings.api_token and authorization != f"Bearer {settings.api_token}":
            raise HTTPException(status_code=401, detail="missing or wrong bearer token")

    Auth = Depends(authorised)

    def record_or_404(study_id: str):
        rec = registry.get(study_id)
        if rec is None:
            raise HTTPException(status_code=404, detail=f"no study {study_id}")
        return rec

    def store_of(study_id: str) -> str:
        record_or_404(study_id)
        path = settings.store_path(study_id)
        if not (path / "zarr.json").exists():
            raise HTTPException(status_code=409, detail="the study has no results yet")
        return str(path)

    @app.exception_handler(SpecError)
    async def spec_error(request: Request, err: SpecError):
        loc = ["body", "spec", *err.field.replace("[", ".").replace("]", "").split(".")]
        return JSONResponse(status_code=422, content={"detail": [{"loc": loc, "msg": str(err), "type": "value_error"}]})

    @app.get("/health", tags=["service"])
    def health() -> dict:
        return {"status": "ok"}

    @app.get("/ready", tags=["service"])
    def ready() -> JSONResponse:
        ok = orchestrator.client is not None or not start_orchestrator
        return JSONResponse(status_code=200 if ok else 503,
                            content={"ready": ok, "dashboard": orchestrator.dashboard_link})

    @app.post("/studies", status_code=202, tags=["studies"], dependencies=[Auth])
    def submit(body: Submission, response: Response,
               idempotency_key: Annotated[str | None, Header(max_length=200)] = None) -> dict:
        study = Study.from_spec(body.spec)  # model-level validation -> 422 via SpecError
        rec, created = registry.create(body.spec.model_dump(), cells_total=study.spec.n_cells,
                                       blocks_total=len(study.blocks()), priority=body.priority,
                                       key=idempotency_key)
        response.headers["Location"] = f"/studies/{rec.id}"
        if not created:
            response.status_code = 200
        return rec.as_dict()

    @app.get("/studies", tags=["studies"], dependencies=[Auth])
    def list_studies(state: Annotated[str | None, Query(pattern="^(" + "|".join(STATES) + ")$")] = None,
                     offset: Annotated[int, Query(ge=0)] = 0, limit: Annotated[int, Query(ge=1, le=500)] = 50) -> dict:
        rows, total = registry.list(state, offset, limit)
        return {"total": total, "offset": offset, "limit": limit, "items": [r.as_dict() for r in rows]}

    @app.get("/studies/{study_id}", tags=["studies"], dependencies=[Auth])
    def status(study_id: str) -> dict:
        return record_or_404(study_id).as_dict()

    @app.post("/studies/{study_id}/cancel", status_code=202, tags=["studies"], dependencies=[Auth])
    def cancel(study_id: str) -> dict:
        rec = record_or_404(study_id)
        if rec.state == "queued":
            return registry.transition(study_id, "cancelled", error="cancelled before start").as_dict()
        if rec.state == RUNNING:
            registry.update(study_id, cancel_requested=True)
            return record_or_404(study_id).as_dict()
        raise HTTPException(status_code=409, detail=f"a {rec.state} study cannot be cancelled")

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

    @app.get("/studies/{study_id}/basin", tags=["queries"], dependencies=[Auth])
    def basin(study_id: str, value: float, format: Format = "json"):
        labels = queries.basin(store_of(study_id), value)
        if format == "png":
            spec = record_or_404(study_id).spec
            return png(plots.basin_png(labels, labels.attrs["catalogue"], spec["grid"]["x"]["coord"] + "1",
                                       spec["grid"]["y"]["coord"] + "1"))
        return _clean({"scan": float(labels.scan), "x": labels.x.values, "y": labels.y.values,
                       "labels": labels.values, "catalogue": labels.attrs["catalogue"]})

    @app.get("/studies/{study_id}/bifurcation", tags=["queries"], dependencies=[Auth])
    def bifurcation(study_id: str, coord: str = "x_s1", x: float | None = None, y: float | None = None,
                    format: Format = "json"):
        try:
            points = queries.bifurcation(store_of(study_id), coord, x, y).load()
        except KeyError:
            raise HTTPException(status_code=422, detail=[{"loc": ["query", "coord"], "msg": f"{coord} is not stored",
                                                          "type": "value_error"}]) from None
        if format == "png":
            return png(plots.bifurcation_png(points, record_or_404(study_id).spec["scan"]["name"], coord))
        return _clean({"scan": points.scan.values, "dims": list(points.dims), "points": points.values})

    @app.get("/studies/{study_id}/dsr", tags=["queries"], dependencies=[Auth])
    def dsr(study_id: str, format: Format = "json"):
        ds = queries.open_study(store_of(study_id))
        mean = ds.dsr.mean(dim=("x", "y")).values
        branches = {}
        if "attractor_branch" in ds:
            curve = queries.dsr_curve(ds)
            branches = {int(b): curve.sel(branch=b).values for b in curve.branch.values}
        if format == "png":
            return png(plots.dsr_png(ds.scan.values, mean, branches, record_or_404(study_id).spec["scan"]["name"]))
        return _clean({"scan": ds.scan.values, "mean_dsr": mean, "branches": branches})

    @app.get("/studies/{study_id}/attractors", tags=["queries"], dependencies=[Auth])
    def attractors(study_id: str, value: float) -> dict:
        ds = queries.open_study(store_of(study_id))
        k = int(np.abs(ds.scan.values - value).argmin())
        return _clean({"scan": float(ds.scan.values[k]), "attractors": queries.catalogue(ds, k).to_dict("records")})

    @app.get("/studies/{study_id}/events", tags=["queries"], dependencies=[Auth])
    def events(study_id: str) -> dict:
        return _clean({"events": queries.events(store_of(study_id)).to_dict("records")})

    @app.get("/studies/{study_id}/trajectory", tags=["queries"], dependencies=[Auth])
    def trajectory(study_id: str, scan: float, x: float, y: float,
                   periods: Annotated[int, Query(ge=1, le=256)] = 8, format: Format = "json"):
        tr = queries.cell_trajectory(record_or_404(study_id).spec, scan, x, y, periods)
        if format == "png":
            return png(plots.phase_png(tr["x_s1"], tr["v_s1"], tr["poincare"]["x_s1"], tr["poincare"]["v_s1"],
                                       tr["backlash"], f"{tr['scan_name']} = {tr['scan']:g}: {tr['motion']}"))
        return _clean({k: v for k, v in tr.items() if k not in ("backlash", "scan_name")})

    # -- the store over HTTP, read-only ------------------------------------------------------
    @app.get("/studies/{study_id}/zarr/{path:path}", tags=["store"], dependencies=[Auth])
    def zarr_file(study_id: str, path: str) -> FileResponse:
        root = Path(store_of(study_id)).resolve()
        target = (root / path).resolve()
        if root not in target.parents and target != root or not target.is_file():
            raise HTTPException(status_code=404, detail="not in the store")
        return FileResponse(target, media_type="application/octet-stream")

    return app
