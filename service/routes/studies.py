"""Study submission and lifecycle."""

from __future__ import annotations

import time
from datetime import datetime, timezone
from typing import Annotated

from fastapi import APIRouter, Body, Header, HTTPException, Query, Response
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from api.spec import SpecFileError, StudySpec, load_spec
from worker.study import Study

from .. import limits
from ..deps import (Auth, FastLaneDep, KernelsDep, OrchestratorDep, RegistryDep, SettingsDep, forget_record,
                    keep_typed, record_or_404, typed, unprocessable)
from ..kernels import KernelState
from ..registry import CANCELLED, DONE, FAILED, QUEUED, RUNNING, STATES, StudyRecord
from ..schemas import StudyList, StudyPublic, StudyStatus

router = APIRouter(prefix="/studies", tags=["studies"], dependencies=[Auth])


class Submission(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    spec: StudySpec = Field(description="the study (see StudySpec); scan and grid (or samples) are required")
    priority: int = Field(default=0, ge=-1000, le=1000, description="higher runs first")


# the spec's sections the page shows a panel (or a control) for
FEATURES = ("orbit_continuation", "physical", "scan2", "samples")


def described(rec: StudyRecord, kernels: KernelState) -> dict:
    """The record with what the study is doing or waiting for: the campaign's phase
    (integrating, labelling, sealing, continuation; its own progress and ETA under
    progress.phase), and a study with nothing done yet while the kernels compile says so, with
    the compilation's step, instead of a silent 0 %."""
    out = rec.as_dict()
    spec = rec.spec or {}
    out["name"], out["tags"] = spec.get("name"), spec.get("tags", [])
    out["scan_name"] = spec.get("scan", {}).get("name")
    out["features"] = [k for k in FEATURES if spec.get(k)]
    if spec.get("scan2"):  # a two-parameter map: its second axis
        out["scan2_name"] = spec["scan2"].get("name")
    current = out["progress"].get("phase")
    if rec.state in (QUEUED, RUNNING) and not rec.cells_done and kernels.compiling:
        out["phase"] = "compiling kernels"
        out["kernels"] = kernels.as_dict()
    elif rec.state == RUNNING and current:
        out["phase"] = current["name"]
    elif rec.state == RUNNING and out["progress"].get("phases"):  # every phase done, the end not yet booked
        out["phase"] = out["progress"]["phases"][-1]["name"]
    elif rec.state in (QUEUED, RUNNING) and not rec.cells_done:
        out["phase"] = "starting" if rec.state == RUNNING else "queued"
    else:
        out["phase"] = rec.state if rec.state != RUNNING else "integrating"
    expires = rec.lease_expires
    late = time.time() - expires if rec.state == RUNNING and expires is not None else 0.0
    if late > 0 and expires is not None:
        out["stale"] = {"since": datetime.fromtimestamp(expires, timezone.utc).isoformat(),
                        "seconds": round(late, 1),
                        "detail": "the owner has not renewed its lease: this is the last progress the registry "
                                  "took (its database cannot be written, or the owner stopped and another "
                                  "process will take the study over)"}
    return out


def _create(spec: StudySpec, priority: int, key: str | None, response: Response, registry, settings) -> dict:
    study = Study.from_spec(spec)  # model-level validation -> 422 via SpecError
    limits.check(study, settings)
    rec, created = registry.create(spec.model_dump(), cells_total=study.spec.n_cells,
                                   blocks_total=len(study.blocks()), priority=priority, key=key)
    keep_typed(rec.id, spec, study)  # validated once, here at the edge: the study's later requests use it
    response.headers["Location"] = f"/studies/{rec.id}"
    if not created:
        response.status_code = 200
    return rec.as_dict()


@router.post("", status_code=202, summary="Submit a study (JSON body {spec, priority})", response_model=StudyPublic,
             response_model_exclude_unset=True)
def submit(body: Submission, response: Response, registry: RegistryDep, settings: SettingsDep,
           idempotency_key: Annotated[str | None, Header(max_length=200)] = None) -> dict:
    return _create(body.spec, body.priority, idempotency_key, response, registry, settings)


@router.post("/text", status_code=202, summary="Submit a study given as YAML or JSON text (the page's form)",
             response_model=StudyPublic, response_model_exclude_unset=True,
             openapi_extra={"requestBody": {"content": {"text/plain": {"schema": {"type": "string"}}}}})
def submit_text(response: Response, registry: RegistryDep, settings: SettingsDep,
                text: Annotated[str, Body(media_type="text/plain", max_length=1_000_000)],
                priority: Annotated[int, Query(ge=-1000, le=1000)] = 0,
                idempotency_key: Annotated[str | None, Header(max_length=200)] = None) -> dict:
    try:
        spec = load_spec(text if "\n" in text else text + "\n")  # a text, never a file name
    except SpecFileError as err:
        raise unprocessable(["body"], str(err)) from None
    except ValidationError as err:  # the same 422 as the JSON route, paths under body.spec
        raise HTTPException(status_code=422, detail=[
            {"loc": ["body", "spec", *e.get("loc", ())], "msg": str(e.get("msg", ""))[:500],
             "type": e.get("type", "value_error")} for e in err.errors()[:50]]) from None
    return _create(spec, priority, idempotency_key, response, registry, settings)


@router.get("", summary="List studies, newest first", response_model=StudyList,
            response_model_exclude_unset=True)
async def list_studies(registry: RegistryDep, kernels: KernelsDep, lane: FastLaneDep,
                       state: Annotated[str | None, Query(pattern="^(" + "|".join(STATES) + ")$")] = None,
                       offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
                       limit: Annotated[int, Query(ge=1, le=500)] = 50) -> dict:
    def read() -> dict:
        rows, total = registry.list(state, offset, limit)
        return {"total": total, "offset": offset, "limit": limit, "items": [described(r, kernels) for r in rows]}
    return await lane.run(read)


def _status(registry, kernels: KernelState, study_id: str) -> dict:
    rec = record_or_404(registry, study_id)
    out = described(rec, kernels)
    try:  # the page's scan slider; a registry row from an older spec version may not validate
        s = typed(rec).spec
        out["scan_values"] = s.scan.array().tolist()
        out["axes"] = [{"name": a.name, "values": a.array().tolist()} for a in s.scan_axes]
        if s.scan2 is not None:
            out["scan2_values"] = s.scan2.array().tolist()
    except ValueError:
        out["scan_values"] = None
    return out


@router.get("/{study_id}", summary="State, progress, ETA and phase of a study", response_model=StudyStatus,
            response_model_exclude_unset=True)
async def status(study_id: str, registry: RegistryDep, kernels: KernelsDep, lane: FastLaneDep) -> dict:
    """On the fast lane (service.deps.FastLane): one registry read, never behind store reads."""
    return await lane.run(_status, registry, kernels, study_id)


@router.post("/{study_id}/cancel", status_code=202, response_model=StudyPublic, response_model_exclude_unset=True)
def cancel(study_id: str, registry: RegistryDep) -> dict:
    rec = record_or_404(registry, study_id)
    if rec.state == QUEUED:
        return registry.transition(study_id, CANCELLED, error="cancelled before start").as_dict()
    if rec.state == RUNNING:
        registry.update(study_id, cancel_requested=True)
        return record_or_404(registry, study_id).as_dict()
    raise HTTPException(status_code=409, detail=f"a {rec.state} study cannot be cancelled")


@router.post("/{study_id}/resume", status_code=202, response_model=StudyPublic, response_model_exclude_unset=True)
def resume(study_id: str, registry: RegistryDep, settings: SettingsDep) -> dict:
    """A failed or cancelled study goes back to the queue, and so does a done one whose store
    does not verify clean. Whatever the deep verification flags is repaired first (damaged
    blocks' markers and chunks removed, the root metadata rebuilt from the registry's spec,
    labels and tables dropped); the study then continues from its store, recomputing
    exactly the damaged blocks and labelling again."""
    rec = record_or_404(registry, study_id)
    if rec.state not in (DONE, FAILED, CANCELLED):
        raise HTTPException(status_code=409, detail=f"a {rec.state} study cannot be resumed")
    store = settings.store(study_id)
    if store.has_data():
        expect: set[tuple[int, ...]] | None = None
        if rec.state == DONE and not (rec.spec or {}).get("samples"):  # every block of a done grid is finished
            expect = set(typed(rec).study.blocks())
        report = store.verify(deep=True, spec=rec.spec, expect_blocks=expect)
        if rec.state == DONE and report.clean:
            raise HTTPException(status_code=409, detail="the study is done and its store verifies clean")
        if not report.clean:
            store.verify(deep=True, repair=True, spec=rec.spec, expect_blocks=expect)
    out = registry.transition(study_id, QUEUED, error=None, cancel_requested=False, finished_at=None,
                              runs=0).as_dict()
    forget_record(study_id)  # repaired: no figure of the damaged store from now on
    return out


@router.delete("/{study_id}", status_code=204)
def delete(study_id: str, registry: RegistryDep, orchestrator: OrchestratorDep) -> Response:
    rec = record_or_404(registry, study_id)
    if rec.state == RUNNING or study_id in orchestrator.running():
        raise HTTPException(status_code=409, detail="cancel the study before deleting it")
    orchestrator.delete_store(study_id)
    registry.delete(study_id)
    forget_record(study_id)
    return Response(status_code=204)
