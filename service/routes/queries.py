"""Results of a study: JSON for programs, NetCDF for xarray (basin, bifurcation: the
study's named view, `api.views`), PNG/SVG/PDF figures for people (the same figures the
page shows). Values outside the study's grid are 422 naming the query field; a scan
value with nothing computed yet is 409 (not a map of "unbounded" cells).

Cheap before expensive: a figure is looked up in the render cache before anything else
(one registry read), its store reads and drawing happen in the render processes; a JSON
result is sized from the spec before it is read (beyond PGT_MAX_RESPONSE_VALUES a 422
names the limit) and encoded on a worker thread, never on the event loop."""

from __future__ import annotations

import json
from typing import Annotated, Callable

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Query, Request, Response
from starlette.concurrency import run_in_threadpool

import figures as plots
from api.spec import StudySpec, has_map
from worker import queries

from .. import limits, render
from ..deps import (Auth, Finite, OptFinite, RegistryDep, RendererDep, SettingsDep, StoreUnreadable, clean,
                    fresh_record, json_response, netcdf_file, reading, recent_record, record_or_404, response_values, store_of,
                    unprocessable)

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


router = APIRouter(prefix="/studies/{study_id}", tags=["queries"], dependencies=[Auth, Depends(known_parameters)])

Format = Annotated[str, Query(pattern="^(json|png|svg|pdf)$", description="json, or a figure: png, svg or pdf")]
DataFormat = Annotated[str, Query(pattern="^(json|png|svg|pdf|netcdf)$", description="json, a figure (png, svg "
                                  "or pdf) or netcdf: the data as xarray gives it (xarray.open_dataset), with "
                                  "the dimensions, coordinates and units of the study's dataset")]
Figure = Annotated[str, Query(pattern="^(png|svg|pdf)$", description="png, svg or pdf")]
Dpi = Annotated[int, Query(ge=50, le=600, description="resolution of a PNG (dots per inch)")]
Size = Annotated[str | None, Query(pattern=r"^[0-9]+(\.[0-9]+)?(mm|cm|in)?$", max_length=16,
                                   description="figure size with its unit: 85mm, 8.5cm, 3.5in (a bare number: "
                                   "inches); default: the figure's own. The figure is exactly this size")]
INCH = {"mm": 25.4, "cm": 2.54, "in": 1.0, "": 1.0}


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




def on_grid(spec: dict, **values: float | None) -> None:
    """422 naming the field for a query value outside the study's scan or grid."""
    s = StudySpec.model_validate(spec)
    at_one_value = [f for f in ("value", "scan") if values.get(f) is not None]
    if s.scan2 is not None and at_one_value:
        # one value of the first scan parameter is a whole slice of points in a map: answering
        # with one of them (or the point whose index is nearest) would be the wrong cells
        raise HTTPException(status_code=409, detail=f"a two-parameter study ({s.scan.name} x {s.scan2.name}): "
                            f"query `{at_one_value[0]}` names one {s.scan.name} value, not a point of the map; "
                            "GET .../map gives its cells (format=netcdf: every variable of the cube)")
    xv, yv = s.initial_axes()  # a sampled study: x is the sample index, y is 0
    axes = {"value": s.scan.array(), "scan": s.scan.array(), "x": xv, "y": yv}
    for field, v in values.items():
        if v is not None:
            queries.nearest_index(axes[field], v, field)  # OutOfGrid: a FieldError, 422 at ["query", field]


def _spec_of(spec: dict) -> StudySpec:
    return StudySpec.model_validate(spec)


def nearest_scan(spec: dict, value: float) -> float:
    values = _spec_of(spec).scan.array()
    return float(values[int(np.abs(values - value).argmin())])


async def _figure(request: Request, renderer, registry, settings, study_id: str, cache: tuple, fmt: str, name: Callable[[dict], str],
                  fn, *args, check: Callable[[dict], None] | None = None) -> Response:
    """A figure: from the cache (per study version) if it was drawn before, with at most one
    registry read a second (deps.recent_record) and no store read; else `check(spec)` (422/409 for the request), then `fn(store,
    spec, *args)` in the render processes, which read the store themselves."""
    hit = _RECENT_NAMES.get((study_id, *cache, fmt))
    rec = fresh_record(study_id) if hit is not None else None  # a likely hit needs no thread
    if rec is None:
        rec = await run_in_threadpool(recent_record, registry, study_id)
    key = (study_id, rec.version, *cache, fmt)
    data = renderer.cached(key)
    if data is not None and hit is not None and hit[0] == rec.version:
        return _as(fmt, data, hit[1])
    if data is None:
        if check is not None:  # validating the spec and pricing the request is work: off the loop
            await run_in_threadpool(check, rec.spec)
        store = await run_in_threadpool(store_of, registry, settings, study_id)
        try:
            data = await renderer.run(key, fn, store, rec.spec, *args)
        except queries.NotComputed as err:
            raise HTTPException(status_code=409, detail=str(err)) from None
        except render.RenderFailed as err:
            raise StoreUnreadable(str(err)) from err
    shown = name(rec.spec)
    if len(_RECENT_NAMES) > 4096:
        _RECENT_NAMES.clear()
    _RECENT_NAMES[(study_id, *cache, fmt)] = (rec.version, shown)
    response = _as(fmt, data, shown)
    request.app.state.answered.put(request, study_id, rec.version, response)  # repeats: service.app.CachedFigures
    return response


# figure -> (study version, file name) of its last answer: a cached figure is answered
# without validating the spec again
_RECENT_NAMES: dict[tuple, tuple[str, str]] = {}


def _as(fmt: str, data: bytes, name: str) -> Response:
    return Response(content=data, media_type=plots.FORMATS[fmt],
                    headers={"Content-Disposition": f'inline; filename="{name}.{fmt}"'})


def _context(registry, settings, study_id: str) -> tuple[str, dict]:
    store = store_of(registry, settings, study_id)
    return store, record_or_404(registry, study_id).spec


def _grid_only(study_id: str, value: float, what: str) -> Callable[[dict], None]:
    def check(spec: dict) -> None:
        on_grid(spec, value=value)
        if not has_map(spec):
            raise HTTPException(status_code=409, detail=f"a sampled study has no {what} over a grid: GET "
                                f"/studies/{study_id}/samples?value={value:g} gives its sampled states by attractor")
    return check


@router.get("/basin", summary="Attractor labels over the initial values at one scan value")
async def basin(study_id: str, request: Request, value: Finite, registry: RegistryDep, settings: SettingsDep, renderer: RendererDep, pub: Publication,
                format: DataFormat = "json", dpi: Dpi = 150):
    if format in plots.FORMATS:
        return await _figure(request, renderer, registry, settings, study_id, ("basin", value, *figure_key(format, dpi, pub)), format,
                             lambda spec: f"basin-{spec['scan']['name']}-{nearest_scan(spec, value):g}",
                             render.basin_plot, value, output(format, dpi, pub), check=_grid_only(study_id, value, "basin map"))
    store, spec = await run_in_threadpool(_context, registry, settings, study_id)
    _grid_only(study_id, value, "basin map")(spec)
    _, nx, ny = _spec_of(spec).shape
    if format == "json":
        response_values(settings, 2 * nx * ny, ["query", "format"], "take the map as format=netcdf or png")
    try:
        labels = await run_in_threadpool(reading, queries.basin, store, value)
    except queries.NotComputed as err:
        raise HTTPException(status_code=409, detail=str(err)) from None
    if format == "netcdf":
        name = f"{study_id}-basin-{spec['scan']['name']}-{float(labels[spec['scan']['name']]):g}.nc"
        return await run_in_threadpool(netcdf_file, settings, lambda: labels, name)
    cat = queries.basin_catalogue(labels)
    xd, yd = labels.dims
    scan_value = float(labels[spec["scan"]["name"]])
    colors = {int(a["label"]): plots.branch_color(int(a.get("branch", -1))) if a.get("branch", -1) >= 0
              else plots.UNLABELLED for a in cat}
    colors.update({k: c for k, (_, c) in plots.RESERVED.items()})
    xn, yn = spec["grid"]["x"]["coord"] + "1", spec["grid"]["y"]["coord"] + "1"

    def points():
        ds = queries.open_study(store)
        k = int(np.abs(ds.scan.values - scan_value).argmin())
        return {str(lab): p[np.isfinite(p).all(axis=1)] for lab, p in queries.attractor_points(ds, k, xn, yn).items()}

    fates = json.loads(labels.attrs.get("fates_json", "[]"))
    reserved = {str(k): n for k, (n, _) in plots.RESERVED.items()}
    reserved[str(plots.TRANSIENT_LABEL)] = plots.transient_legend(fates)  # their fate: the sets' exit distributions
    return await run_in_threadpool(json_response, {
        "scan_name": spec["scan"]["name"], "scan": scan_value, "x_name": xn, "y_name": yn,
        "x": labels[xd].values, "y": labels[yd].values, "labels": labels.values, "catalogue": cat,
        "partial": bool(labels.attrs.get("partial", 0)), "colors": {str(k): v for k, v in colors.items()},
        "reserved": reserved, "fates": fates,
        "points": await run_in_threadpool(reading, points)})


@router.get("/bifurcation", summary="Poincare points along the scan, coloured by branch and motion class")
async def bifurcation(study_id: str, request: Request, registry: RegistryDep, settings: SettingsDep, renderer: RendererDep, pub: Publication,
                      coord: Annotated[str, Query(max_length=16)] = "x_s1", x: OptFinite = None, y: OptFinite = None,
                      format: DataFormat = "json", dpi: Dpi = 150):
    def check(spec: dict) -> None:
        on_grid(spec, x=x, y=y)
        if coord not in spec.get("store", {}).get("poincare_coords", ["x_s1", "v_s1"]):
            raise unprocessable(["query", "coord"], f"{coord} is not stored")

    if format in plots.FORMATS:
        return await _figure(request, renderer, registry, settings, study_id, ("bifurcation", coord, x, y, *figure_key(format, dpi, pub)), format,
                             lambda spec: f"bifurcation-{coord}", render.bifurcation_plot, coord, x, y, output(format, dpi, pub),
                             check=check)
    store, spec = await run_in_threadpool(_context, registry, settings, study_id)
    check(spec)
    if format == "netcdf":
        return await run_in_threadpool(netcdf_file, settings, lambda: queries.bifurcation(store, coord, x, y),
                                       f"{study_id}-bifurcation-{coord}.nc")
    s = _spec_of(spec)
    n, nx, ny = s.shape
    response_values(settings, n * (1 if x is not None else nx) * (1 if y is not None else ny)
                    * s.integration.n_record, ["query", "format"],
                    "take one initial value (x and y), or the points as format=netcdf")
    points = await run_in_threadpool(reading, lambda: queries.bifurcation(store, coord, x, y).load())
    return await run_in_threadpool(json_response, {"scan_name": spec["scan"]["name"],
                                                   "scan": points[spec["scan"]["name"]].values,
                                                   "dims": list(points.dims), "points": points.values})


@router.get("/fractions", summary="Basin fraction of every branch along the scan")
async def fractions(study_id: str, request: Request, registry: RegistryDep, settings: SettingsDep, renderer: RendererDep, pub: Publication,
                    format: Format = "json", dpi: Dpi = 150):
    if format in plots.FORMATS:
        return await _figure(request, renderer, registry, settings, study_id, ("fractions", *figure_key(format, dpi, pub)), format,
                             lambda spec: "fractions", render.fractions_plot, output(format, dpi, pub))
    store, spec = await run_in_threadpool(_context, registry, settings, study_id)
    f = await run_in_threadpool(reading, queries.fractions, store)
    return await run_in_threadpool(json_response, {"scan_name": spec["scan"]["name"], "scan": f["scan"],
                  "branches": {str(b): v for b, v in f["branches"].items()},
                  "reserved": {plots.RESERVED[r][0]: v for r, v in f["reserved"].items()},
                  # the binomial standard error sqrt(S (1 - S) / N) of every fraction, N per scan
                  # value (docs/campaign.md, "Basin stability": exact for random samples, an
                  # approximation for a grid)
                  "n": f["n"], "branches_err": {str(b): v for b, v in f["branches_err"].items()},
                  "reserved_err": {plots.RESERVED[r][0]: v for r, v in f["reserved_err"].items()}})


@router.get("/basin-stability", summary="Basin stability: each attractor's fraction with its standard error and N, "
            "per scan value")
def basin_stability(study_id: str, registry: RegistryDep, settings: SettingsDep) -> dict:
    store, spec = _context(registry, settings, study_id)
    frame = reading(queries.basin_stability, store)
    return clean({"scan_name": spec["scan"]["name"], "sampled": not has_map(spec),
                  "error": "binomial standard error sqrt(S (1 - S) / N); fraction_asymptotic: as t -> infinity, the "
                  "cells past their predictability horizon through their sets' exit distributions, its error with "
                  "the exit shares' sampling", "rows": frame.to_dict("records")})


@router.get("/fates", summary="Where the chaotic sets' escapes lead: per set its cells past the predictability "
            "horizon, the followed ones, and the exit distribution with 95 % intervals")
def fates(study_id: str, registry: RegistryDep, settings: SettingsDep,
          at_periods: Annotated[float | None, Query(ge=0, le=1e9, allow_inf_nan=False,
                                                    description="also the basin fractions at this finite time "
                                                    "(periods), what a brute force that long would find: the "
                                                    "past-horizon cells through their sets' escape rates and exit "
                                                    "distributions")] = None) -> dict:
    """The cells past their predictability horizon have no individual fate: each chaotic set
    of each scan value with its escape rate and exit distribution (docs/model.md, fates), and
    with `at_periods` the fractions at that time; 409 before the study is labelled (or, for
    `at_periods`, in a store without escape rates per set)."""
    store, spec = _context(registry, settings, study_id)
    ds = reading(queries.open_study, store)
    if "fate_set_scan" not in ds:
        raise HTTPException(status_code=409, detail="the study is not labelled yet: its fates come with the labels")
    out: dict = {"scan_name": spec["scan"]["name"], "sets": reading(queries.fate_sets, ds)}
    if at_periods is not None:
        if "fate_entry" not in ds:
            raise HTTPException(status_code=409, detail="this store has no escape rates per chaotic set (format 6 "
                                "on): recompute the study for fractions at a finite time")
        frame = reading(queries.fractions_at, ds, at_periods)
        out.update(at_periods=at_periods, fractions_at=frame.to_dict("records"))
    return clean(out)


@router.get("/samples", summary="The initial states at one scan value by the attractor they reach (a projection "
            "onto two coordinates as a figure)")
async def samples(study_id: str, request: Request, value: Finite, registry: RegistryDep, settings: SettingsDep, renderer: RendererDep, pub: Publication,
                  coords: Annotated[str | None, Query(max_length=400, description="comma-separated state "
                                                      "coordinates (x_s1, v_r2, ...); a figure needs two; "
                                                      "default: all (JSON), x_s1,v_s1 (figure)")] = None,
                  label: Annotated[int | None, Query(ge=-4, le=10**6)] = None,
                  branch: Annotated[int | None, Query(ge=-4, le=10**6)] = None,
                  format: Format = "json", dpi: Dpi = 150):
    names = [c.strip() for c in coords.split(",")] if coords else None
    if format in plots.FORMATS:
        names = names or ["x_s1", "v_s1"]
        if len(names) != 2:
            raise unprocessable(["query", "coords"], f"a figure needs two coordinates, got {len(names)}")
        return await _figure(request, renderer, registry, settings, study_id, ("samples", value, tuple(names), label, branch,
                                                                      *figure_key(format, dpi, pub)), format,
                             lambda spec: f"samples-{spec['scan']['name']}-{nearest_scan(spec, value):g}",
                             render.samples_plot, value, names, label, branch, output(format, dpi, pub),
                             check=lambda spec: on_grid(spec, value=value))
    store, spec = await run_in_threadpool(_context, registry, settings, study_id)
    on_grid(spec, value=value)
    _, nx, ny = _spec_of(spec).shape
    response_values(settings, nx * ny * (3 + (len(names) if names else 12)), ["query", "coords"],
                    "ask for fewer coordinates, one label or branch, or the figure")
    try:
        frame = await run_in_threadpool(reading, queries.sampled_states, store, value, names, label, branch)
    except queries.NotComputed as err:
        raise HTTPException(status_code=409, detail=str(err)) from None
    return await run_in_threadpool(json_response, {"scan_name": spec["scan"]["name"], "scan": frame.attrs["scan"],
                                                   "columns": list(frame.columns), "rows": frame.to_numpy()})


@router.get("/dsr", summary="DSR, DIR and BDIR per branch along the scan")
async def dsr(study_id: str, request: Request, registry: RegistryDep, settings: SettingsDep, renderer: RendererDep, pub: Publication,
              format: Format = "json", dpi: Dpi = 150):
    if format in plots.FORMATS:
        return await _figure(request, renderer, registry, settings, study_id, ("dsr", *figure_key(format, dpi, pub)), format, lambda spec: "rates",
                             render.rates_plot, output(format, dpi, pub))
    store, spec = await run_in_threadpool(_context, registry, settings, study_id)
    r = await run_in_threadpool(reading, queries.rate_curves, store)
    return await run_in_threadpool(json_response, {"scan_name": spec["scan"]["name"], "scan": r["scan"], "mean_dsr": r["mean"]["dsr"],
                  "mean": r["mean"], "branches": {str(b): v for b, v in r["branches"]["dsr"].items()},
                  "rates": {name: {str(b): v for b, v in c.items()} for name, c in r["branches"].items()}})


@router.get("/attractors", summary="The attractor catalogue at one scan value")
def attractors(study_id: str, value: Finite, registry: RegistryDep, settings: SettingsDep) -> dict:
    store, spec = _context(registry, settings, study_id)
    on_grid(spec, value=value)

    def read():
        ds = queries.open_study(store)
        k = queries.nearest_index(ds.scan.values, value, "value")
        return {"scan": float(ds.scan.values[k]), "attractors": queries.catalogue(ds, k).to_dict("records")}
    return clean(reading(read))


@router.get("/events", summary="Bifurcation events along the scan")
def events(study_id: str, registry: RegistryDep, settings: SettingsDep,
           basin_changes: Annotated[bool, Query(description="also basin changes between persisting attractors")]
           = False) -> dict:
    store = store_of(registry, settings, study_id)
    return clean({"events": reading(lambda: queries.events(store, basin_changes).to_dict("records"))})


@router.get("/branches", summary="Fig. 15-style branch diagram: responses along the scan and their bifurcations")
async def branches(study_id: str, request: Request, registry: RegistryDep, settings: SettingsDep, renderer: RendererDep, pub: Publication,
                   format: Format = "json", dpi: Dpi = 150):
    if format in plots.FORMATS:
        return await _figure(request, renderer, registry, settings, study_id, ("branches", *figure_key(format, dpi, pub)), format,
                             lambda spec: "branches", render.branches_plot, output(format, dpi, pub))
    store, spec = await run_in_threadpool(_context, registry, settings, study_id)
    nodes = await run_in_threadpool(reading, queries.branch_nodes, store)
    ev = await run_in_threadpool(reading, lambda: queries.events(store).to_dict("records"))
    return await run_in_threadpool(json_response, {"scan_name": spec["scan"]["name"], "nodes": nodes, "events": ev})


@router.get("/sections", summary="Crossings of the sections Pi_s and Pi_b along the scan (Figs. 10b/12b)")
async def sections(study_id: str, request: Request, registry: RegistryDep, settings: SettingsDep, renderer: RendererDep, pub: Publication,
                   format: Format = "json", dpi: Dpi = 150,
                   section: Annotated[int | None, Query(ge=-1, le=1)] = None):
    if section == 0:
        raise unprocessable(["query", "section"], "1 (Pi_s) or -1 (Pi_b)")
    if format in plots.FORMATS:
        return await _figure(request, renderer, registry, settings, study_id, ("sections", *figure_key(format, dpi, pub)), format,
                             lambda spec: "sections", render.sections_plot, output(format, dpi, pub))
    store, spec = await run_in_threadpool(_context, registry, settings, study_id)
    frame = await run_in_threadpool(reading, queries.sections, store, section)
    response_values(settings, frame.size, ["query", "section"], "ask for one section, or the figure")
    return await run_in_threadpool(json_response, {"scan_name": spec["scan"]["name"], "columns": list(frame.columns),
                                                   "rows": frame.to_numpy()})


@router.get("/trajectory", summary="One stored cell: its stored class and evidence, every state coordinate over "
            "time on its stored attractor (drawn from its stored final state), the spectrum of one coordinate, "
            "optionally its transient replayed from t = 0")
async def trajectory(study_id: str, request: Request, scan: Finite, x: Finite, y: Finite, registry: RegistryDep,
                     settings: SettingsDep, renderer: RendererDep, pub: Publication,
                     periods: Annotated[int, Query(ge=1, le=4096, description="forcing periods drawn on the "
                                                   "attractor (within the operator's step limit)")] = 8,
                     coord: Annotated[str, Query(max_length=16, description="the coordinate whose spectrum is "
                                                 "given (FFT over the periods drawn; frequency in units of the "
                                                 "mesh frequency)")] = "x_s1",
                     transient: Annotated[bool, Query(description="also the transient from t = 0 (x_s1, v_s1 at "
                                                      "every t = k T), replayed for exactly the stored transient, "
                                                      "with the capture point")] = False,
                     max_points: Annotated[int | None, Query(ge=16, le=10**9, description="samples of the dense "
                                                             "series (and periods of the transient) sent at most: "
                                                             "beyond, every stride-th is kept (`stride` says which); "
                                                             "default and upper limit: the operator's "
                                                             "PGT_MAX_TRAJECTORY_POINTS")] = None,
                     format: Format = "json", dpi: Dpi = 150):
    points = settings.max_trajectory_points if max_points is None else max_points
    if points > settings.max_trajectory_points:
        raise unprocessable(["query", "max_points"], f"at most {settings.max_trajectory_points} points "
                            "(operator setting PGT_MAX_TRAJECTORY_POINTS); longer series are decimated to it")

    def check(spec: dict) -> None:
        on_grid(spec, scan=scan, x=x, y=y)
        steps = limits.trajectory_steps(spec, periods, scan, transient)
        if steps > settings.max_trajectory_steps:
            raise unprocessable(["query", "periods"], f"worst case {steps} RK4 steps (the periods drawn, and the "
                                f"replayed transient if asked for); at most {settings.max_trajectory_steps} "
                                "(PGT_MAX_TRAJECTORY_STEPS)")

    if format in plots.FORMATS:
        return await _figure(request, renderer, registry, settings, study_id,
                             ("trajectory", scan, x, y, periods, transient, coord, points,
                              *figure_key(format, dpi, pub)), format,
                             lambda spec: "trajectory", render.trajectory, scan, x, y, periods, transient,
                             output(format, dpi, pub), coord, points, check=check)
    store, spec = await run_in_threadpool(_context, registry, settings, study_id)
    await run_in_threadpool(check, spec)
    try:  # integrated and encoded in a render process: the bytes come back
        data = await renderer.run(None, render.trajectory, store, spec, scan, x, y, periods, transient, None, coord,
                                  points)
    except queries.NotComputed as err:
        raise HTTPException(status_code=409, detail=str(err)) from None
    except render.RenderFailed as err:
        raise StoreUnreadable(str(err)) from err
    return json_response(data)


@router.get("/escape-rates", summary="Escape rate from the chaotic set per scan value (transient chaos)")
async def escape_rates(study_id: str, request: Request, registry: RegistryDep, settings: SettingsDep, renderer: RendererDep, pub: Publication,
                       format: DataFormat = "json", dpi: Dpi = 150):
    """kappa per period with its standard error (or a 95 % bound without an escape), the
    escapes and cell-periods it rests on, the cells left chaotic transients, and the
    Kaplan-Meier survival curve; a figure draws the survival curves with their fits."""
    if format in plots.FORMATS:
        return await _figure(request, renderer, registry, settings, study_id, ("survival", *figure_key(format, dpi, pub)), format,
                             lambda spec: "survival", render.survival_plot, output(format, dpi, pub))
    store, spec = await run_in_threadpool(_context, registry, settings, study_id)
    if format == "netcdf":
        return await run_in_threadpool(netcdf_file, settings, lambda: queries.survival(store),
                                       f"{study_id}-survival.nc")
    frame = await run_in_threadpool(reading, queries.escape_rates, store)
    if frame.empty:
        raise HTTPException(status_code=409, detail="the study is not labelled yet: escape rates come with it")
    curves = await run_in_threadpool(reading, lambda: queries.survival(store).load())
    return await run_in_threadpool(json_response, {
        "scan_name": spec["scan"]["name"], "columns": list(frame.columns), "rows": frame.to_numpy(),
        "survival_time": curves["survival_time"].values, "survival": curves.values})


@router.get("/lifetime", summary="Transient-lifetime map: how long each initial value wanders before capture")
async def lifetime(study_id: str, request: Request, value: Finite, registry: RegistryDep, settings: SettingsDep,
                   renderer: RendererDep, pub: Publication, format: DataFormat = "json", dpi: Dpi = 150):
    if format in plots.FORMATS:
        return await _figure(request, renderer, registry, settings, study_id, ("lifetime", value, *figure_key(format, dpi, pub)), format,
                             lambda spec: "lifetime", render.lifetime_plot, value, output(format, dpi, pub),
                             check=_grid_only(study_id, value, "lifetime map"))
    store, spec = await run_in_threadpool(_context, registry, settings, study_id)
    _grid_only(study_id, value, "lifetime map")(spec)
    _, nx, ny = _spec_of(spec).shape
    if format == "json":
        response_values(settings, 2 * nx * ny, ["query", "format"], "take the map as format=netcdf or png")
    try:
        times = await run_in_threadpool(reading, queries.lifetime_map, store, value)
    except queries.NotComputed as err:
        raise HTTPException(status_code=409, detail=str(err)) from None
    if format == "netcdf":
        return await run_in_threadpool(netcdf_file, settings, lambda: times, f"{study_id}-lifetime-{value:g}.nc")
    xd, yd = times.dims
    return await run_in_threadpool(json_response, {"scan_name": spec["scan"]["name"], "scan": float(times[spec["scan"]["name"]]),
                  "x_name": xd, "y_name": yd, "x": times[xd].values, "y": times[yd].values,
                  "transient_periods": times.values, "captured": json.loads(times.attrs["captured_json"])})


MapView = Annotated[str, Query(pattern="^(response|coexistence|dsr)$", description="response: the class of each "
                               "initial value's response (period n, quasi-periodic, chaotic, unbounded, undetermined) "
                               "over the two parameters; coexistence: the number of coexisting responses per "
                               "parameter point; dsr: the DSR of each initial value")]


def _map_check(study_id: str, view: str, x: float | None, y: float | None) -> Callable[[dict], None]:
    def check(spec: dict) -> None:
        s = _spec_of(spec)
        if s.scan2 is None:
            raise HTTPException(status_code=409, detail=f"study {study_id} has one scan axis: a map needs a spec "
                                "with scan2 (GET .../fractions, .../bifurcation show a one-axis study)")
        on_grid(spec, x=x, y=y)
        _, nx, ny = s.shape
        panels = (1 if x is not None else nx) * (1 if y is not None else ny)
        if view != "coexistence" and panels > render.MAX_MAP_PANELS:
            raise unprocessable(["query", "x"], f"{panels} initial values are more panels than a figure takes "
                                f"({render.MAX_MAP_PANELS}): choose one with x and y")
    return check


@router.get("/map", summary="Two-parameter map (spec scan2): the response of each initial value, coexisting "
            "responses or DSR over both scan parameters")
async def parameter_map(study_id: str, request: Request, registry: RegistryDep, settings: SettingsDep,
                        renderer: RendererDep, pub: Publication, view: MapView = "response", x: OptFinite = None,
                        y: OptFinite = None, format: DataFormat = "json", dpi: Dpi = 150):
    check = _map_check(study_id, view, x, y)
    if format in plots.FORMATS:
        return await _figure(request, renderer, registry, settings, study_id,
                             ("map", view, x, y, *figure_key(format, dpi, pub)), format,
                             lambda spec: f"map-{view}-{spec['scan']['name']}-{spec['scan2']['name']}",
                             render.map_plot, view, x, y, output(format, dpi, pub), check=check)
    store, spec = await run_in_threadpool(_context, registry, settings, study_id)
    check(spec)
    if format == "json":
        n, nx, ny = _spec_of(spec).shape
        response_values(settings, 3 * n * (1 if x is not None else nx) * (1 if y is not None else ny),
                        ["query", "format"], "take one initial value (x and y), or the map as format=netcdf")
    try:
        m = await run_in_threadpool(reading, queries.parameter_map, store, x, y)
    except queries.NotComputed as err:
        raise HTTPException(status_code=409, detail=str(err)) from None
    first, second = m.attrs["scan"], m.attrs["scan2"]
    if format == "netcdf":
        return await run_in_threadpool(netcdf_file, settings, lambda: m, f"{study_id}-map-{first}-{second}.nc")
    xd, yd = m.response.dims[2:]
    codes = {int(k): v for k, v in zip(m.response.attrs["flag_values"], m.response.attrs["flag_meanings"].split())}
    return await run_in_threadpool(json_response, {
        "scan_name": first, "scan2_name": second, "scan": m[first].values, "scan2": m[second].values,
        "x_name": xd, "y_name": yd, "x": m[xd].values, "y": m[yd].values,
        "dims": list(m.response.dims), "response": m.response.values, "response_codes": {str(k): v for k, v in
                                                                                         codes.items()},
        "colors": {str(k): plots.response_class_color(k) for k in codes},
        "label": m.label.values, "dsr": m.dsr.values, "n_attractors": m.n_attractors.values,
        "n_unbounded": m.n_unbounded.values, "n_undetermined": m.n_undetermined.values})


@router.get("/orbit-continuation", summary="Continued periodic-orbit branches (stable and unstable), their located "
            "bifurcations and two-parameter curves (spec orbit_continuation)")
async def orbit_continuation(study_id: str, request: Request, registry: RegistryDep, settings: SettingsDep, renderer: RendererDep,
                             pub: Publication, view: Annotated[str, Query(pattern="^(branches|curves)$", description="a figure's view: "
                                             "branches (on the grid's bifurcation diagram, with multipliers) or "
                                             "curves (two-parameter)")] = "branches",
                             y_range: Annotated[str, Query(pattern="^(branches|grid)$", description="view=branches: "
                                                "the top panel's y-range fitted to the continued branches (default) "
                                                "or to every grid point")] = "branches",
                             format: DataFormat = "json", dpi: Dpi = 150):
    def check(spec: dict) -> None:
        if not spec.get("orbit_continuation"):
            raise unprocessable(["path", "study_id"], "this study has no orbit_continuation in its spec")

    def drawable(spec: dict) -> None:
        # a continuation that found no branch has nothing to draw: its reason, not a figure
        # of an empty axis (the JSON and NetCDF answer it with 200 and the reason)
        check(spec)
        try:
            ds = queries.orbit_continuation(store_of(registry, settings, study_id))
        except queries.NotComputed as err:
            raise HTTPException(status_code=409, detail=str(err)) from None
        if not ds.sizes.get("branch", 0):  # no branch: no curve either (curves start on a branch's points)
            raise HTTPException(status_code=409, detail="the orbit continuation has no branch to draw: "
                                f"{ds.attrs.get('reason') or 'none was found'}")

    if format in plots.FORMATS:
        return await _figure(request, renderer, registry, settings, study_id,
                             ("orbit-continuation", view, y_range, *figure_key(format, dpi, pub)), format,
                             lambda spec: f"orbit-continuation-{view}", render.continuation_plot, view,
                             output(format, dpi, pub), y_range, check=drawable)
    store, spec = await run_in_threadpool(_context, registry, settings, study_id)
    check(spec)
    if format == "netcdf":
        return await run_in_threadpool(netcdf_file, settings, lambda: queries.orbit_continuation(store)
                                       .drop_vars(["bifurcation_type", "curve_type"]),
                                       f"{study_id}-orbit-continuation.nc")
    def read() -> dict:
        ds = queries.orbit_continuation(store)
        evidence = json.loads(ds.attrs.get("bifurcation_evidence", "[]"))
        return {"status": ds.attrs.get("status", "ok"), "reason": ds.attrs.get("reason", ""),
                "parameter": list(ds.attrs.get("parameter", [])),
                "branches": [{"branch": b, "period": int(ds["branch_period"][b]), "parent": int(ds["branch_parent"][b]),
                              "stop": ds.attrs["branch_stop"][b],
                              "value": ds["value"].values[ds["point_branch"].values == b],
                              "stable": ds["stable"].values[ds["point_branch"].values == b],
                              "spectral_radius": ds["spectral_radius"].values[ds["point_branch"].values == b],
                              "x_s1": ds["cycle_x_s1"].values[ds["point_branch"].values == b]}
                             for b in range(ds.sizes.get("branch", 0))],
                "bifurcations": [{"type": str(ds["bifurcation_type"].values[i]), "branch": int(ds["bifurcation_branch"][i]),
                                  "value": float(ds["bifurcation_value"][i]), "tolerance": float(ds["bifurcation_tolerance"][i]),
                                  "state": ds["bifurcation_state"].values[i], "evidence": evidence[i]}
                                 for i in range(ds.sizes.get("bifurcation", 0))],
                "curves": [{"type": str(ds["curve_type"].values[c]), "second": ds.attrs["curve_parameters"][c],
                            "value": ds["curve_value"].values[ds["curve_point_curve"].values == c],
                            "value2": ds["curve_value2"].values[ds["curve_point_curve"].values == c]}
                           for c in range(ds.sizes.get("curve", 0))],
                "failures": json.loads(ds.attrs.get("failures", "[]")),
                "tried": json.loads(ds.attrs.get("tried", "[]")),
                "duplicates": json.loads(ds.attrs.get("duplicates", "[]"))}

    return clean(await run_in_threadpool(reading, read))
