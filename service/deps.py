"""What the routers share: the app's objects as typed dependencies, auth, and the helpers
that turn store and registry faults into status codes a client can act on."""

from __future__ import annotations

import hmac
import logging
import math
import os
import tempfile
import time
from typing import Annotated, Any, Callable

import numpy as np
from fastapi import Depends, Header, HTTPException, Query, Request
from fastapi.responses import FileResponse
from starlette.background import BackgroundTask

from worker import queries
from worker.study import FieldError

from . import render
from .kernels import KernelWarmup
from .orchestrator import Orchestrator
from .registry import Registry, StudyRecord
from .settings import Settings

log = logging.getLogger("pgt.app")


def _settings(request: Request) -> Settings:
    return request.app.state.settings


def _registry(request: Request) -> Registry:
    return request.app.state.registry


def _orchestrator(request: Request) -> Orchestrator:
    return request.app.state.orchestrator


def _renderer(request: Request) -> render.Renderer:
    return request.app.state.renderer


def _kernels(request: Request) -> KernelWarmup:
    return request.app.state.kernels


SettingsDep = Annotated[Settings, Depends(_settings)]
RegistryDep = Annotated[Registry, Depends(_registry)]
OrchestratorDep = Annotated[Orchestrator, Depends(_orchestrator)]
RendererDep = Annotated[render.Renderer, Depends(_renderer)]
KernelsDep = Annotated[KernelWarmup, Depends(_kernels)]

Finite = Annotated[float, Query(allow_inf_nan=False, ge=-1e6, le=1e6)]
OptFinite = Annotated[float | None, Query(allow_inf_nan=False, ge=-1e6, le=1e6)]


def token_ok(settings: Settings, authorization: str | None) -> bool:
    if not settings.api_token:
        return True
    # constant time: the comparison must not tell how much of a guess was right
    return authorization is not None and hmac.compare_digest(authorization.encode(),
                                                             f"Bearer {settings.api_token}".encode())


def authorised(settings: SettingsDep, authorization: Annotated[str | None, Header()] = None) -> None:
    if not token_ok(settings, authorization):
        raise HTTPException(status_code=401, detail="missing or wrong bearer token",
                            headers={"WWW-Authenticate": 'Bearer realm="pgt-study"'})


Auth = Depends(authorised)


class StoreUnreadable(Exception):
    """A store whose chunks cannot be decoded (truncated, overwritten): a 409, not a 500."""


def record_or_404(registry: Registry, study_id: str) -> StudyRecord:
    rec = registry.get(study_id)
    if rec is None:
        raise HTTPException(status_code=404, detail=f"no study {study_id}")
    return rec


def store_of(registry: Registry, settings: Settings, study_id: str) -> str:
    """The study's store URL (a local path or an object-store URL; the read paths get
    the storage options from fsspec's defaults, see Settings.export_store_options)."""
    record_or_404(registry, study_id)
    store = settings.store(study_id)
    if not store.exists():
        raise HTTPException(status_code=409, detail="the study has no results yet")
    return store.url


# What reading a damaged or vanished store raises: I/O errors (OSError: a missing or
# unreadable file, an object store's failure) and the decoders' (blosc: RuntimeError; zarr's
# metadata and chunk shapes: ValueError). Anything else is a bug and stays a 500.
DECODING_ERRORS = (OSError, RuntimeError, ValueError, EOFError)


def reading(fn: Callable[..., Any], *args: Any) -> Any:
    """Run a store read; a store that cannot be decoded or read is the study's problem (409).
    A FieldError (a ValueError) is the request's: it passes to its 422."""
    try:
        return fn(*args)
    except FieldError:
        raise
    except DECODING_ERRORS as err:
        log.warning("store read failed: %s: %s", type(err).__name__, err)
        raise StoreUnreadable(f"{type(err).__name__}: {err}") from err


def unprocessable(loc: list[str], msg: str) -> HTTPException:
    return HTTPException(status_code=422, detail=[{"loc": loc, "msg": msg, "type": "value_error"}])


def clean(value: Any) -> Any:
    """JSON-safe: NaN/inf -> None, numpy -> Python."""
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return clean(value.tolist())
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


NETCDF_TYPE = "application/x-netcdf"


def netcdf_file(settings: Settings, view: Callable[[], Any], filename: str) -> FileResponse:
    """A view of a study (what `view()` returns: a Dataset or DataArray) as a NetCDF-4 file
    to download. Written to a temporary file under the data root, not memory: a whole
    study can be large; the file is removed once sent."""
    folder = settings.data_root / "exports"
    folder.mkdir(parents=True, exist_ok=True)
    for stale in folder.glob("*.nc"):  # a download cut short never runs its clean-up task
        try:
            if time.time() - stale.stat().st_mtime > 3600:
                stale.unlink()  # safe under a transfer still reading it: its open file stays
        except OSError:
            pass
    fd, path = tempfile.mkstemp(suffix=".nc", dir=folder)
    os.close(fd)
    try:
        reading(lambda: queries.write_netcdf(view(), path))
    except BaseException:
        os.unlink(path)
        raise
    return FileResponse(path, media_type=NETCDF_TYPE, filename=filename, background=BackgroundTask(os.unlink, path))
