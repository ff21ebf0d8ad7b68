"""What the routers share: the app's objects as typed dependencies, auth, and the helpers
that turn store and registry faults into status codes a client can act on."""

from __future__ import annotations

import asyncio
import functools
import hashlib
import hmac
import logging
import os
import shutil
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Annotated, Any, Callable

from fastapi import Depends, Header, HTTPException, Query, Request
from fastapi.responses import FileResponse
from starlette.background import BackgroundTask

from api.spec import StudySpec
from worker import queries
from worker.study import FieldError, Study

from . import render
from .cache import Bounded
from .encoding import clean, json_response  # noqa: F401 -- the routers' one import of them
from .kernels import KernelState
from .orchestrator import Orchestrator
from .registry import Registry, StudyRecord
from .settings import Settings

log = logging.getLogger("pgt.app")


# The dependencies are coroutines: FastAPI runs a plain function dependency on the request
# thread pool, where under load every request (status included) would queue for a thread
# only to read an attribute.
async def _settings(request: Request) -> Settings:
    return request.app.state.settings


async def _registry(request: Request) -> Registry:
    return request.app.state.registry


async def _orchestrator(request: Request) -> Orchestrator:
    return request.app.state.orchestrator


async def _renderer(request: Request) -> render.Renderer:
    return request.app.state.renderer


async def _kernels(request: Request) -> KernelState:
    return request.app.state.kernels


class FastLane:
    """Threads of their own for the cheap reads (status, list, ready: one registry query
    each), so that they never wait for a thread behind store reads and exports, which run
    on the request thread pool."""

    def __init__(self, threads: int = 4) -> None:
        self._threads = threads
        self._pool: ThreadPoolExecutor | None = None  # started on first use, again after a close (lifespans)
        self._lock = threading.Lock()

    def _executor(self) -> ThreadPoolExecutor:
        with self._lock:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(self._threads, thread_name_prefix="pgt-fast")
            return self._pool

    async def run(self, fn: Callable[..., Any], *args: Any) -> Any:
        return await asyncio.get_running_loop().run_in_executor(self._executor(), functools.partial(fn, *args))

    def close(self) -> None:
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)


async def _fast_lane(request: Request) -> FastLane:
    return request.app.state.fast_lane


SettingsDep = Annotated[Settings, Depends(_settings)]
RegistryDep = Annotated[Registry, Depends(_registry)]
OrchestratorDep = Annotated[Orchestrator, Depends(_orchestrator)]
RendererDep = Annotated[render.Renderer, Depends(_renderer)]
KernelsDep = Annotated[KernelState, Depends(_kernels)]
FastLaneDep = Annotated[FastLane, Depends(_fast_lane)]

Finite = Annotated[float, Query(allow_inf_nan=False, ge=-1e6, le=1e6)]
OptFinite = Annotated[float | None, Query(allow_inf_nan=False, ge=-1e6, le=1e6)]


def token_ok(settings: Settings, authorization: str | None) -> bool:
    if not settings.api_token:
        return True
    # constant time: the comparison must not tell how much of a guess was right
    return authorization is not None and hmac.compare_digest(authorization.encode(),
                                                             f"Bearer {settings.api_token}".encode())


async def authorised(settings: SettingsDep, authorization: Annotated[str | None, Header()] = None) -> None:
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


# study id -> its record as read at most RECENT_SECONDS ago (service.cache: 4096 studies)
RECENT_SECONDS = 1.0
_RECENT: Bounded[StudyRecord] = Bounded(max_entries=4096, max_age=RECENT_SECONDS)


def fresh_record(study_id: str) -> StudyRecord | None:
    """The record if `recent_record` read it within RECENT_SECONDS; never a registry read
    (safe on the event loop)."""
    return _RECENT.get(study_id)


def forget_record(study_id: str) -> None:
    """A study changed by a request here (deleted, resumed): no figure of the old one from now on."""
    _RECENT.pop(study_id)
    _TYPED.pop(study_id)


def recent_record(registry: Registry, study_id: str) -> StudyRecord:
    """The record as read at most RECENT_SECONDS ago: a figure served from the cache needs
    only its version, and forty clients polling one figure must not be forty registry reads
    a round (each one holds the GIL the event loop and status need). A figure is at most
    that much older than the study."""
    rec = fresh_record(study_id)
    if rec is not None:
        return rec
    t = time.monotonic()
    rec = record_or_404(registry, study_id)
    _RECENT.put(study_id, rec, at=t)
    return rec


class Typed:
    """A study's spec validated (StudySpec) and, when asked for, its Study built: once per
    process and study (`typed`), not once per request and helper."""

    def __init__(self, spec: StudySpec, study: Study | None = None) -> None:
        self.spec = spec
        if study is not None:
            self.__dict__["study"] = study

    @functools.cached_property
    def study(self) -> Study:
        return Study.from_spec(self.spec)


# study id -> its Typed spec (service.cache: 4096 studies). A study's spec never changes once
# submitted (Registry.create is the only writer of it), so the study id is the whole key.
_TYPED: Bounded[Typed] = Bounded(max_entries=4096)


def typed(rec: StudyRecord) -> Typed:
    """The record's spec, typed: validated on the first use in this process (a ValueError
    for a spec that no longer validates, as StudySpec.model_validate raises it)."""
    found = _TYPED.get(rec.id)
    if found is None:
        found = Typed(StudySpec.model_validate(rec.spec))
        _TYPED.put(rec.id, found)
    return found


def keep_typed(study_id: str, spec: StudySpec, study: Study) -> None:
    """A study just submitted: its spec validated and its Study built at the edge, kept."""
    _TYPED.put(study_id, Typed(spec, study))


# A figure's answer may be kept by a client and asked for again with If-None-Match: it must
# be revalidated on every use (a running study's figures change), and the ETag (the bytes'
# digest) lets the service answer a repeat with 304 and no body.
FIGURE_CACHE_CONTROL = "no-cache"

# what AnsweredFigures keeps of an answer: study id, version, headers, body, ETag
Answer = tuple[str, str, list, bytes, bytes]


class AnsweredFigures:
    """Figures as they were answered, by request path and query string, with the study
    version they show: `CachedFigures` (service.app) answers a repeat from here before any
    routing, while the study's record read within RECENT_SECONDS still has that version.
    Bound: `max_bytes` of bodies (service.cache)."""

    def __init__(self, max_bytes: int = 64 * 2**20) -> None:
        self._entries: Bounded[Answer] = Bounded(max_bytes=max_bytes, size=lambda answer: len(answer[3]))

    def put(self, request: Request, study_id: str, version: str, response: Any) -> None:
        """Keep `response` for repeats, and give it (and them) the validators: ETag and Cache-Control."""
        body = bytes(response.body)
        etag = f'"{hashlib.blake2b(body, digest_size=16).hexdigest()}"'
        response.headers["ETag"] = etag
        response.headers["Cache-Control"] = FIGURE_CACHE_CONTROL
        key = (request.url.path, request.scope.get("query_string", b""))
        headers = [(k, v) for k, v in response.raw_headers]
        self._entries.put(key, (study_id, version, headers, body, etag.encode()))

    def lookup(self, path: str, query: bytes) -> Answer | None:
        """(study id, version, headers, body, ETag) of the last answer to this request, whatever
        the study's version now."""
        return self._entries.get((path, query))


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


NETCDF_TYPE = "application/x-netcdf"


def netcdf_file(settings: Settings, view: Callable[[], Any], filename: str,
                field: tuple[str, ...] = ("query", "format")) -> FileResponse:
    """A view of a study (what `view()` returns: a lazy Dataset or DataArray) as a NetCDF-4
    file to download, streamed from a temporary file under the data root: written chunk by
    chunk (memory stays that of a chunk whatever the study's size), sent in pieces, removed
    once sent. Beyond PGT_MAX_EXPORT_BYTES (the view's size before compression) it is a 422
    naming `field`; beyond the free disk it is a 507, before anything is written."""
    folder = settings.data_root / "exports"
    folder.mkdir(parents=True, exist_ok=True)
    for stale in folder.glob("*.nc"):  # a download cut short never runs its clean-up task
        try:
            if time.time() - stale.stat().st_mtime > 3600:
                stale.unlink()  # safe under a transfer still reading it: its open file stays
        except OSError:
            pass
    obj = reading(view)
    size = int(obj.nbytes)
    if size > settings.max_export_bytes:
        raise unprocessable(list(field), f"the export is {size / 2**20:.1f} MiB before compression; this service "
                            f"exports at most {settings.max_export_bytes / 2**20:.1f} MiB at once "
                            "(operator setting PGT_MAX_EXPORT_BYTES): export fewer variables or a part")
    free = shutil.disk_usage(folder).free
    if size > free:
        raise HTTPException(status_code=507, detail=f"the export needs up to {size / 2**20:.1f} MiB; "
                            f"{free / 2**20:.1f} MiB are free under the service's data root")
    fd, path = tempfile.mkstemp(suffix=".nc", dir=folder)
    os.close(fd)
    try:
        reading(queries.write_netcdf, obj, path)
    except BaseException:
        os.unlink(path)
        raise
    return FileResponse(path, media_type=NETCDF_TYPE, filename=filename, background=BackgroundTask(os.unlink, path))


def response_values(settings: Settings, n: int, field: list[str], hint: str) -> None:
    """A 422 naming `field` for a JSON result of more than PGT_MAX_RESPONSE_VALUES numbers,
    decided before anything is read."""
    if n > settings.max_response_values:
        raise unprocessable(field, f"the result has {n} values; a JSON result has at most "
                            f"{settings.max_response_values} (operator setting PGT_MAX_RESPONSE_VALUES): {hint}")
