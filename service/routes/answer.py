"""The skeleton of every query and figure route of a study (service.routes.queries,
service.routes.maps): `Asked`, a dependency that looks the study up, checks the request
against its typed spec, resolves the scan value once, opens the store once, runs the read
or the drawing off the event loop and encodes the answer; what a route adds is what it asks.

Errors map the same way for all: no study 404; no results yet, nothing computed where the
query looks, a store that cannot be read 409; a value off the grid or a request beyond the
operator's limits 422 naming the query field.

Order, as the routes have always answered: a figure is looked up in the caches before
anything else (at most one registry read a second, deps.recent_record), then the request
is checked, then the store; a data answer reads the record and finds the store first, then
checks the request."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Query, Request, Response
from starlette.concurrency import run_in_threadpool

import figures as plots
from worker import queries

from .. import render
from ..cache import Bounded
from ..deps import (RegistryDep, RendererDep, SettingsDep, StoreUnreadable, Typed, fresh_record, json_response,
                    netcdf_file, reading, recent_record, record_or_404, response_values, typed, unprocessable)
from ..registry import StudyRecord

INCH = {"mm": 25.4, "cm": 2.54, "in": 1.0, "": 1.0}
Dpi = Annotated[int, Query(ge=50, le=600, description="resolution of a PNG (dots per inch)")]
Size = Annotated[str | None, Query(pattern=r"^[0-9]+(\.[0-9]+)?(mm|cm|in)?$", max_length=16,
                                   description="figure size with its unit: 85mm, 8.5cm, 3.5in (a bare number: "
                                   "inches); default: the figure's own. The figure is exactly this size")]


def known_parameters(request: Request) -> None:
    """422 naming every query parameter the route does not take (`?width=3.5` on a route
    without it, a typo like `?valeu=4.4`): silently ignoring one gives the wrong figure."""
    route = request.scope.get("route")
    if route is None or not hasattr(route, "dependant"):
        return
    known, todo = set(), [route.dependant]
    while todo:  # the route's own query parameters and its dependencies' (FastAPI's own walk is private)
        dependant = todo.pop()
        known |= {p.alias for p in dependant.query_params}
        todo.extend(dependant.dependencies)
    unknown = sorted(set(request.query_params) - known)
    if unknown:
        raise HTTPException(status_code=422, detail=[
            {"loc": ["query", name], "msg": f"unknown query parameter {name!r}; this route takes: "
             f"{', '.join(sorted(known))}", "type": "value_error"} for name in unknown])


def inches(value: str | None, field: str) -> float | None:
    if value is None:
        return None
    number = value.rstrip("mcin")
    size = float(number) / INCH[value[len(number):]]
    if not 0.8 <= size <= 20:
        raise unprocessable(["query", field], f"{value} is {size:.2f} in; a figure is 0.8 to 20 in (20 to 508 mm)")
    return size


def _without_physical(request: Request, registry) -> list[str]:
    """The studies of this figure request whose spec has no physical section (a study route's
    path names one, /compare's `studies` several; an unknown one is left to the route's 404)."""
    sid = request.path_params.get("study_id")
    ids = [sid] if sid else (request.query_params.get("studies") or "").split(",")
    missing = []
    for i in filter(None, ids):
        rec = registry.get(i)
        if rec is not None and not (rec.spec or {}).get("physical"):
            missing.append(i)
    return missing


def publication(request: Request, registry: RegistryDep, width: Size = None, height: Size = None,
                font_size: Annotated[float | None, Query(ge=4, le=30, description="font size in points (default "
                                                         "9); legends and ticks a little smaller")] = None,
                title: Annotated[bool, Query(description="the figure's title (off for a paper's own caption)")]
                = True,
                panel: Annotated[str | None, Query(max_length=32, pattern="^[a-z_]+$", description="one panel of "
                                                   "a multi-panel figure: trajectory phase|time|spectrum|transient, "
                                                   "dsr dsr|dir|bdir, escape-rates curves|rates")] = None,
                units: Annotated[str | None, Query(pattern="^(physical|dimensionless)$", description="physical: axes in "
                                            "um, mm/s, Hz, N where the spec's physical section gives the scales; "
                                            "dimensionless: the model's own (x_s1 / D0); default: physical "
                                            "where the spec has a physical section, else dimensionless")]
                = None) -> dict:
    """The publication options of every figure (format and dpi are each route's own).
    units=physical asked for by name of a study without a physical section is a 422 at
    `units`: the figure would silently be dimensionless, not what was asked for."""
    if units == "physical":
        missing = _without_physical(request, registry)
        if missing:
            raise unprocessable(["query", "units"], f"units=physical, but {', '.join(missing)} has no physical "
                                "section in its spec (its scales D0, w_n): add one, or units=dimensionless")
    return {"width": inches(width, "width"), "height": inches(height, "height"), "font_size": font_size,
            "title": title, "panel": panel, "physical": units != "dimensionless"}


Publication = Annotated[dict, Depends(publication)]


def output(fmt: str, dpi: int, pub: dict) -> plots.Output:
    return plots.Output(fmt, dpi, **pub)


def figure_key(fmt: str, dpi: int, pub: dict) -> tuple:
    return (fmt, dpi, *sorted(pub.items()))


def as_figure(fmt: str, data: bytes, name: str) -> Response:
    return Response(content=data, media_type=plots.FORMATS[fmt],
                    headers={"Content-Disposition": f'inline; filename="{name}.{fmt}"'})


# a figure's request (study id, what it draws, format and options) -> (study version, file
# name) of its last answer (service.cache: 4096 figures): a cached figure is answered without
# checking the request against the spec again
_NAMES: Bounded[tuple[str, str]] = Bounded(max_entries=4096)
SCAN_INDEX = object()  # among a figure's arguments: the scan index the request's check resolved


class Asked:
    """One request of one study's results. The record (`rec`), the typed spec (`typed`),
    the resolved scan value (`scan_index`, `scan_value`) and the opened store (`ds`) are each
    looked up once, whatever the route's checks, names and reads ask of them."""

    def __init__(self, study_id: str, request: Request, registry: RegistryDep, settings: SettingsDep,
                 renderer: RendererDep) -> None:
        self.study_id, self.request = study_id, request
        self.registry, self.settings, self.renderer = registry, settings, renderer
        self.rec: StudyRecord | None = None
        self.store = ""  # its URL, once `context` found it
        self._ds: Any = None
        self._scan: int | None = None
        self._slice: int | None = None  # a map's slice of fixed scan2 (`along`), and its grid value
        self._value2: float | None = None

    # -- the study ------------------------------------------------------------------------
    @property
    def spec(self) -> dict:
        assert self.rec is not None, "the record is read first (figure, context)"
        return self.rec.spec

    @property
    def typed(self) -> Typed:
        assert self.rec is not None, "the record is read first (figure, context)"
        return typed(self.rec)

    def along(self, value2: float | None) -> None:
        """The slice of fixed scan2 a request reads (`value2`, its nearest grid value): a
        two-parameter study's views along the scan and at one point read that slice as a
        one-axis study (queries.map_slice), on the real axis. 422 at `value2`: missing for a
        map, given for a one-axis study, or off the grid."""
        s = self.typed.spec
        if s.scan2 is None:
            if value2 is not None:
                raise unprocessable(["query", "value2"], f"study {self.study_id} has one scan axis "
                                    f"({s.scan.name}): value2 is the second parameter of a two-parameter map")
            return
        second = s.scan2.array()
        if value2 is None:
            raise unprocessable(["query", "value2"], f"a two-parameter study ({s.scan.name} x {s.scan2.name}): "
                                f"give value2, the {s.scan2.name} of the slice along {s.scan.name} "
                                f"({second.min():g} to {second.max():g}, {len(second)} values), or GET .../map")
        self._slice = queries.nearest_index(second, value2, "value2")  # OutOfGrid: 422 at value2
        self._value2 = float(second[self._slice])

    def on_grid(self, value2: float | None = None, **values: float | None) -> None:
        """422 naming the field for a query value outside the study's scan or grid; a map's
        point is (`value`, `value2`): `value2` missing on a map, or given on a one-axis study,
        is a 422 at it (`along`). The scan value is resolved here, once (`scan_index`: its
        index in the slice of a map)."""
        s = self.typed.spec
        if value2 is not None or (s.scan2 is not None and any(values.get(f) is not None for f in ("value", "scan"))):
            self.along(value2)
        xv, yv = s.initial_axes()  # a sampled study: x is the sample index, y is 0
        for field, v in values.items():
            if v is None:
                continue
            if field in ("value", "scan"):
                self._scan = queries.nearest_index(s.scan.array(), v, field)  # OutOfGrid: 422 at the field
            else:
                queries.nearest_index({"x": xv, "y": yv}[field], v, field)

    def scan_index(self, value: float) -> int:
        """The index of the scan value nearest `value` (resolved by `on_grid` if it ran): in
        a map, its index in the slice `along` chose."""
        if self._scan is None:
            self._scan = queries.nearest_index(self.typed.spec.scan.array(), value, "value")
        return self._scan

    def point_index(self, value: float) -> int:
        """The store's flattened scan index of the point (value, the slice's value2)."""
        return self.scan_index(value) + (self._slice or 0) * len(self.typed.spec.scan.array())

    def scan_value(self, value: float) -> float:
        return float(self.typed.spec.scan.array()[self.scan_index(value)])

    def heading(self) -> dict:
        """The scan's name in a JSON answer, and a map's slice (scan2_name, value2) where one is read."""
        s2 = self.typed.spec.scan2
        out: dict = {"scan_name": self.typed.spec.scan.name}
        if s2 is not None and self._value2 is not None:
            out.update(scan2_name=s2.name, value2=self._value2)
        return out

    def at2(self) -> str:
        """`-<scan2 name><value2>` for a file name of a map's slice, '' otherwise."""
        s2 = self.typed.spec.scan2
        return "" if s2 is None or self._value2 is None else f"-{s2.name}{self._value2:g}"

    # -- a figure -----------------------------------------------------------------------------
    async def figure(self, what: tuple, fmt: str, dpi: int, pub: dict, name: Callable[[Asked], str],
                     fn: Callable[..., bytes], *args: Any, check: Callable[[Asked], None] | None = None) -> Response:
        """A figure: from the cache (per study version) if it was drawn before, with at most one
        registry read a second and no store read; else `check(self)` (422/409 for the request),
        then `fn(store, spec, *args)` in the render processes, which read the store themselves."""
        cache = (*what, *figure_key(fmt, dpi, pub))
        hit = _NAMES.get((self.study_id, *cache, fmt))
        rec = fresh_record(self.study_id) if hit is not None else None  # a likely hit needs no thread
        if rec is None:
            rec = await run_in_threadpool(recent_record, self.registry, self.study_id)
        self.rec = rec
        key = (self.study_id, rec.version, *cache, fmt)
        data = self.renderer.cached(key)
        if data is not None and hit is not None and hit[0] == rec.version:
            return as_figure(fmt, data, hit[1])
        if data is None:
            if check is not None:  # validating the spec and pricing the request is work: off the loop
                await run_in_threadpool(check, self)
            await run_in_threadpool(self._find_store)
            data = await self.draw(fn, *(self._scan if a is SCAN_INDEX else a for a in args), key=key)
        shown = name(self)
        _NAMES.put((self.study_id, *cache, fmt), (rec.version, shown))
        response = as_figure(fmt, data, shown)
        self.request.app.state.answered.put(self.request, self.study_id, rec.version, response)  # repeats
        return response

    async def draw(self, fn: Callable[..., bytes], *args: Any, key: tuple | None = None) -> bytes:
        """`fn(store, spec, *args)` in a render process (its bytes cached under `key`, if one)."""
        if self._value2 is not None:  # a map's slice: drawn from it as from a one-axis study
            fn, args = render.on_slice, (self._value2, fn, *args)
        try:
            return await self.renderer.run(key, fn, self.store, self.spec, *args)
        except queries.NotComputed as err:
            raise HTTPException(status_code=409, detail=str(err)) from None
        except render.RenderFailed as err:
            raise StoreUnreadable(str(err)) from err

    # -- data ---------------------------------------------------------------------------------
    def _find_store(self) -> None:
        store = self.settings.store(self.study_id)
        if not store.exists():
            raise HTTPException(status_code=409, detail="the study has no results yet")
        self.store = store.url

    def _context(self, check: Callable[[Asked], None] | None) -> None:
        self.rec = record_or_404(self.registry, self.study_id)
        self._find_store()
        if check is not None:
            check(self)

    async def context(self, check: Callable[[Asked], None] | None = None) -> Asked:
        """The record (404) and the store (409: no results yet), then `check(self)`."""
        await run_in_threadpool(self._context, check)
        return self

    def sync_context(self, check: Callable[[Asked], None] | None = None) -> Asked:
        """`context` for a route run on the request thread pool."""
        self._context(check)
        return self

    def ds(self) -> Any:
        """The store opened (lazily), once a request (call it on a thread: `read`)."""
        if self._ds is None:
            self._ds = queries.open_study(self.store)
            if self._value2 is not None:
                self._ds = queries.map_slice(self._ds, self._value2)
        return self._ds

    def read(self, fn: Callable[..., Any], *args: Any, pending: bool = False) -> Any:
        """`fn(store, *args)`, the store opened once a request: one that cannot be read is a 409
        (deps.reading); `pending`: nothing computed yet where `fn` looks is a 409 too."""
        try:
            return reading(lambda: fn(self.ds(), *args))
        except queries.NotComputed as err:
            if not pending:
                raise
            raise HTTPException(status_code=409, detail=str(err)) from None

    async def aread(self, fn: Callable[..., Any], *args: Any, pending: bool = False) -> Any:
        """`read` on a worker thread."""
        return await run_in_threadpool(functools.partial(self.read, fn, *args, pending=pending))

    async def netcdf(self, view: Callable[[Any], Any], what: str) -> Response:
        """`view(store)` as the NetCDF file `<study id>-<what>.nc`."""
        return await run_in_threadpool(netcdf_file, self.settings, lambda: view(self.ds()), f"{self.study_id}-{what}.nc")

    async def json(self, value: Any) -> Response:
        return await run_in_threadpool(json_response, value)

    def values(self, n: int, field: str, hint: str) -> None:
        """422 at `field` for a JSON answer of more than PGT_MAX_RESPONSE_VALUES numbers."""
        response_values(self.settings, n, ["query", field], hint)


async def _asked(study_id: str, request: Request, registry: RegistryDep, settings: SettingsDep,
                 renderer: RendererDep) -> Asked:
    return Asked(study_id, request, registry, settings, renderer)  # a coroutine: no thread for it


Ask = Annotated[Asked, Depends(_asked)]

