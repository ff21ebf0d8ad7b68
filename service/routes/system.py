"""Health, readiness (with the kernel compilation's state) and the model's parameters."""

from __future__ import annotations

import asyncio
from typing import Annotated

from fastapi import APIRouter, Header, Request
from fastapi.responses import JSONResponse

from worker.study import parameter_table
from worker.study.units import physical_table

from ..deps import FastLaneDep, KernelsDep, OrchestratorDep, RegistryDep, SettingsDep, clean, token_ok
from ..schemas import Health, Parameters

router = APIRouter(tags=["service"])


@router.get("/health", response_model=Health)
async def health() -> dict:
    return {"status": "ok"}


@router.get("/ready")
async def ready(request: Request, registry: RegistryDep, orchestrator: OrchestratorDep, settings: SettingsDep,
                kernels: KernelsDep, lane: FastLaneDep,
                authorization: Annotated[str | None, Header()] = None) -> JSONResponse:
    """Ready when the scheduler is connected and the database answers, checked within
    ~3 s; `kernels` says whether the first compilation is still running (studies wait for
    it); the dashboard link only for authenticated callers (the dashboard has no auth).
    Nothing here waits on the scheduler: its state and dashboard link are what the
    orchestrator last saw (a blocking RPC to a scheduler that just died gave a 500)."""
    scheduler = orchestrator.scheduler_ok or not request.app.state.start_orchestrator
    try:
        await asyncio.wait_for(lane.run(registry.ping), timeout=3)
        database, db_error = True, None
    except Exception as err:  # timeout or a driver error: either way not ready
        database, db_error = False, type(err).__name__
    ok = scheduler and database
    body: dict = {"ready": ok, "scheduler": scheduler, "database": database, "kernels": kernels.as_dict()}
    if not scheduler and orchestrator.scheduler_error:
        body["scheduler_error"] = orchestrator.scheduler_error
    if db_error:
        body["database_error"] = db_error
    loopback = request.client is not None and request.client.host in ("127.0.0.1", "::1")
    if settings.api_token and token_ok(settings, authorization) or not settings.api_token and loopback:
        body["dashboard"] = orchestrator.dashboard_link
    return JSONResponse(status_code=200 if ok else 503, content=body)


@router.get("/parameters", summary="Model parameters a spec's params can set: kind, default, unit, description, range; the physical "
            "section's fields with their units",
            response_model=Parameters)
def parameters() -> dict:
    return clean({"parameters": parameter_table(), "physical": physical_table()})
