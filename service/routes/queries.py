"""Results of a study along its scan and at one scan value: JSON for programs, NetCDF for
xarray (basin, bifurcation: the study's named view, `api.views`), PNG/SVG/PDF figures for
people (the same figures the page shows). Values outside the study's grid are 422 naming
the query field; a scan value with nothing computed yet is 409 (not a map of "unbounded"
cells). One scan value is `value` on every route (/trajectory also takes `scan`, its old
name there, deprecated).

Every route is the skeleton of service.routes.answer (`Asked`) and what it asks: a figure
is looked up in the render cache before anything else (one registry read), its store
reads and drawing happen in the render processes; a JSON result is sized from the spec
before it is read (beyond PGT_MAX_RESPONSE_VALUES a 422 names the limit) and encoded on a
worker thread, never on the event loop. The two-parameter map, the orbit continuation and
the escape rates are in service.routes.maps."""

from __future__ import annotations

import json
from typing import Annotated, Callable

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Query

import figures as plots
from api.spec import has_map
from worker import queries

from .. import limits, render
from ..deps import Auth, Finite, OptFinite, clean, unprocessable
from .answer import (SCAN_INDEX, Ask, Asked, Dpi, Publication, as_figure, figure_key, known_parameters,  # noqa: F401
                     output, publication)

router = APIRouter(prefix="/studies/{study_id}", tags=["queries"], dependencies=[Auth, Depends(known_parameters)])

Format = Annotated[str, Query(pattern="^(json|png|svg|pdf)$", description="json, or a figure: png, svg or pdf")]
DataFormat = Annotated[str, Query(pattern="^(json|png|svg|pdf|netcdf)$", description="json, a figure (png, svg "
                                  "or pdf) or netcdf: the data as xarray gives it (xarray.open_dataset), with "
                                  "the dimensions, coordinates and units of the study's dataset")]
Figure = Annotated[str, Query(pattern="^(png|svg|pdf)$", description="png, svg or pdf")]
Value2 = Annotated[float | None, Query(allow_inf_nan=False, ge=-1e6, le=1e6, description="a two-parameter map "
                                       "(spec scan2): the scan2 value (its nearest grid value) of the slice along "
                                       "the first scan this view reads; required there, refused on a one-axis study")]


def along(value2: float | None) -> Callable[[Asked], None]:
    return lambda q: q.along(value2)


def grid_only(value: float, what: str, value2: float | None = None) -> Callable[[Asked], None]:
    def check(q: Asked) -> None:
        q.on_grid(value=value, value2=value2)
        if not has_map(q.spec):
            raise HTTPException(status_code=409, detail=f"a sampled study has no {what} over a grid: GET "
                                f"/studies/{q.study_id}/samples?value={value:g} gives its sampled states by attractor")
    return check


@router.get("/basin", summary="Attractor labels over the initial values at one scan value")
async def basin(q: Ask, value: Finite, pub: Publication, value2: Value2 = None, format: DataFormat = "json",
                dpi: Dpi = 150):
    check = grid_only(value, "basin map", value2)
    if format in plots.FORMATS:
        return await q.figure(("basin", value, value2), format, dpi, pub,
                              lambda q: f"basin-{q.spec['scan']['name']}-{q.scan_value(value):g}{q.at2()}",
                              render.basin_plot, value, output(format, dpi, pub), SCAN_INDEX, check=check)
    await q.context(check)
    spec = q.spec
    _, nx, ny = q.typed.spec.shape
    if format == "json":
        q.values(2 * nx * ny, "format", "take the map as format=netcdf or png")
    labels = await q.aread(queries.basin, value, q.scan_index(value), pending=True)
    if format == "netcdf":
        return await q.netcdf(lambda _: labels, f"basin-{spec['scan']['name']}-"
                              f"{float(labels[spec['scan']['name']]):g}{q.at2()}")
    cat = queries.basin_catalogue(labels)
    xd, yd = labels.dims
    scan_value = float(labels[spec["scan"]["name"]])
    colors = {int(a["label"]): plots.branch_color(int(a.get("branch", -1))) if a.get("branch", -1) >= 0
              else plots.UNLABELLED for a in cat}
    colors.update({k: c for k, (_, c) in plots.RESERVED.items()})
    xn, yn = spec["grid"]["x"]["coord"] + "1", spec["grid"]["y"]["coord"] + "1"
    fates = json.loads(labels.attrs.get("fates_json", "[]"))
    reserved = {str(k): n for k, (n, _) in plots.RESERVED.items()}
    reserved[str(plots.TRANSIENT_LABEL)] = plots.transient_legend(fates)  # their fate: the sets' exit distributions
    points = await q.aread(queries.attractor_points, q.scan_index(value), xn, yn)
    return await q.json({
        **q.heading(), "scan": scan_value, "x_name": xn, "y_name": yn,
        "x": labels[xd].values, "y": labels[yd].values, "labels": labels.values, "catalogue": cat,
        "partial": bool(labels.attrs.get("partial", 0)), "colors": {str(k): v for k, v in colors.items()},
        "reserved": reserved, "fates": fates,
        "points": {str(lab): p[np.isfinite(p).all(axis=1)] for lab, p in points.items()}})


@router.get("/bifurcation", summary="Poincare points along the scan, coloured by branch and motion class")
async def bifurcation(q: Ask, pub: Publication, coord: Annotated[str, Query(max_length=16)] = "x_s1",
                      x: OptFinite = None, y: OptFinite = None, value2: Value2 = None, format: DataFormat = "json",
                      dpi: Dpi = 150):
    def check(q: Asked) -> None:
        q.along(value2)
        q.on_grid(x=x, y=y)
        if coord not in q.spec.get("store", {}).get("poincare_coords", ["x_s1", "v_s1"]):
            raise unprocessable(["query", "coord"], f"{coord} is not stored")

    if format in plots.FORMATS:
        return await q.figure(("bifurcation", coord, x, y, value2), format, dpi, pub,
                              lambda q: f"bifurcation-{coord}{q.at2()}",
                              render.bifurcation_plot, coord, x, y, output(format, dpi, pub), check=check)
    await q.context(check)
    if format == "netcdf":
        return await q.netcdf(lambda ds: queries.bifurcation(ds, coord, x, y), f"bifurcation-{coord}{q.at2()}")
    s = q.typed.spec
    n, nx, ny = len(s.scan.array()), *s.shape[1:]
    q.values(n * (1 if x is not None else nx) * (1 if y is not None else ny) * s.integration.n_record, "format",
             "take one initial value (x and y), or the points as format=netcdf")
    points = await q.aread(lambda ds: queries.bifurcation(ds, coord, x, y).load())
    name = q.spec["scan"]["name"]
    return await q.json({**q.heading(), "scan": points[name].values, "dims": list(points.dims),
                         "points": points.values})


@router.get("/fractions", summary="Basin fraction of every branch along the scan")
async def fractions(q: Ask, pub: Publication, value2: Value2 = None, format: Format = "json", dpi: Dpi = 150):
    if format in plots.FORMATS:
        return await q.figure(("fractions", value2), format, dpi, pub, lambda q: f"fractions{q.at2()}",
                              render.fractions_plot, output(format, dpi, pub), check=along(value2))
    await q.context(along(value2))
    f = await q.aread(queries.fractions)
    return await q.json({**q.heading(), "scan": f["scan"],
                         "branches": {str(b): v for b, v in f["branches"].items()},
                         "reserved": {plots.RESERVED[r][0]: v for r, v in f["reserved"].items()},
                         # the binomial standard error sqrt(S (1 - S) / N) of every fraction, N per scan
                         # value (docs/campaign.md, "Basin stability": exact for random samples, an
                         # approximation for a grid)
                         "n": f["n"], "branches_err": {str(b): v for b, v in f["branches_err"].items()},
                         "reserved_err": {plots.RESERVED[r][0]: v for r, v in f["reserved_err"].items()}})


@router.get("/basin-stability", summary="Basin stability: each attractor's fraction with its standard error and N, "
            "per scan value")
def basin_stability(q: Ask, value2: Value2 = None) -> dict:
    q.sync_context(along(value2))
    frame = q.read(queries.basin_stability)
    return clean({**q.heading(), "sampled": not has_map(q.spec),
                  "error": "binomial standard error sqrt(S (1 - S) / N); fraction_asymptotic: as t -> infinity, the "
                  "cells past their predictability horizon through their sets' exit distributions, its error with "
                  "the exit shares' sampling", "rows": frame.to_dict("records")})


@router.get("/fates", summary="Where the chaotic sets' escapes lead: per set its cells past the predictability "
            "horizon, the followed ones, and the exit distribution with 95 % intervals")
def fates(q: Ask, at_periods: Annotated[float | None, Query(ge=0, le=1e9, allow_inf_nan=False,
                                                            description="also the basin fractions at this finite "
                                                            "time (periods), what a brute force that long would "
                                                            "find: the past-horizon cells through their sets' "
                                                            "escape rates and exit distributions")] = None,
          value2: Value2 = None) -> dict:
    """The cells past their predictability horizon have no individual fate: each chaotic set
    of each scan value with its escape rate and exit distribution (docs/model.md, fates), and
    with `at_periods` the fractions at that time; 409 before the study is labelled (or, for
    `at_periods`, in a store without escape rates per set)."""
    q.sync_context(along(value2))
    ds = q.read(lambda ds: ds)
    if "fate_set_scan" not in ds:
        raise HTTPException(status_code=409, detail="the study is not labelled yet: its fates come with the labels")
    out: dict = {**q.heading(), "sets": q.read(queries.fate_sets)}
    if at_periods is not None:
        if "fate_entry" not in ds:
            raise HTTPException(status_code=409, detail="this store has no escape rates per chaotic set (format 6 "
                                "on): recompute the study for fractions at a finite time")
        frame = q.read(queries.fractions_at, at_periods)
        out.update(at_periods=at_periods, fractions_at=frame.to_dict("records"))
    return clean(out)


@router.get("/samples", summary="The initial states at one scan value by the attractor they reach (a projection "
            "onto two coordinates as a figure)")
async def samples(q: Ask, value: Finite, pub: Publication,
                  coords: Annotated[str | None, Query(max_length=400, description="comma-separated state "
                                                      "coordinates (x_s1, v_r2, ...); a figure needs two; "
                                                      "default: all (JSON), x_s1,v_s1 (figure)")] = None,
                  label: Annotated[int | None, Query(ge=-4, le=10**6)] = None,
                  branch: Annotated[int | None, Query(ge=-4, le=10**6)] = None, value2: Value2 = None,
                  format: Format = "json", dpi: Dpi = 150):
    names = [c.strip() for c in coords.split(",")] if coords else None
    if format in plots.FORMATS:
        names = names or ["x_s1", "v_s1"]
        if len(names) != 2:
            raise unprocessable(["query", "coords"], f"a figure needs two coordinates, got {len(names)}")
        return await q.figure(("samples", value, tuple(names), label, branch, value2), format, dpi, pub,
                              lambda q: f"samples-{q.spec['scan']['name']}-{q.scan_value(value):g}{q.at2()}",
                              render.samples_plot, value, names, label, branch, output(format, dpi, pub),
                              check=lambda q: q.on_grid(value=value, value2=value2))
    await q.context(lambda q: q.on_grid(value=value, value2=value2))
    _, nx, ny = q.typed.spec.shape
    q.values(nx * ny * (3 + (len(names) if names else 12)), "coords",
             "ask for fewer coordinates, one label or branch, or the figure")
    frame = await q.aread(queries.sampled_states, value, names, label, branch, pending=True)
    return await q.json({**q.heading(), "scan": frame.attrs["scan"],
                         "columns": list(frame.columns), "rows": frame.to_numpy()})


@router.get("/dsr", summary="DSR, DIR and BDIR per branch along the scan")
async def dsr(q: Ask, pub: Publication, value2: Value2 = None, format: Format = "json", dpi: Dpi = 150):
    if format in plots.FORMATS:
        return await q.figure(("dsr", value2), format, dpi, pub, lambda q: f"rates{q.at2()}", render.rates_plot,
                              output(format, dpi, pub), check=along(value2))
    await q.context(along(value2))
    r = await q.aread(queries.rate_curves)
    return await q.json({**q.heading(), "scan": r["scan"], "mean_dsr": r["mean"]["dsr"],
                         "mean": r["mean"], "branches": {str(b): v for b, v in r["branches"]["dsr"].items()},
                         "rates": {name: {str(b): v for b, v in c.items()} for name, c in r["branches"].items()}})


@router.get("/attractors", summary="The attractor catalogue at one scan value")
def attractors(q: Ask, value: Finite, value2: Value2 = None) -> dict:
    q.sync_context(lambda q: q.on_grid(value=value, value2=value2))
    k = q.scan_index(value)
    return clean(q.read(lambda ds: {**q.heading(), "scan": float(ds.scan.values[k]),
                                    "attractors": queries.catalogue(ds, k).to_dict("records")}))


@router.get("/events", summary="Bifurcation events along the scan")
def events(q: Ask, basin_changes: Annotated[bool, Query(description="also basin changes between persisting "
                                                        "attractors")] = False,
           value2: Value2 = None) -> dict:
    """A map's events: along one slice with `value2`, else every slice's, each row with its
    scan and scan2 values."""
    q.sync_context(lambda q: q.along(value2) if value2 is not None or q.typed.spec.scan2 is None else None)
    return clean({**q.heading(), "events": q.read(lambda ds: queries.events(ds, basin_changes).to_dict("records"))})


@router.get("/branches", summary="Fig. 15-style branch diagram: responses along the scan and their bifurcations")
async def branches(q: Ask, pub: Publication, value2: Value2 = None, format: Format = "json", dpi: Dpi = 150):
    if format in plots.FORMATS:
        return await q.figure(("branches", value2), format, dpi, pub, lambda q: f"branches{q.at2()}",
                              render.branches_plot, output(format, dpi, pub), check=along(value2))
    await q.context(along(value2))
    nodes = await q.aread(queries.branch_nodes)
    ev = await q.aread(lambda ds: queries.events(ds).to_dict("records"))
    return await q.json({**q.heading(), "nodes": nodes, "events": ev})


@router.get("/sections", summary="Crossings of the sections Pi_s and Pi_b along the scan (Figs. 10b/12b)")
async def sections(q: Ask, pub: Publication, format: Format = "json", dpi: Dpi = 150,
                   section: Annotated[int | None, Query(ge=-1, le=1)] = None, value2: Value2 = None):
    if section == 0:
        raise unprocessable(["query", "section"], "1 (Pi_s) or -1 (Pi_b)")
    if format in plots.FORMATS:
        return await q.figure(("sections", value2), format, dpi, pub, lambda q: f"sections{q.at2()}",
                              render.sections_plot, output(format, dpi, pub), check=along(value2))
    await q.context(along(value2))
    frame = await q.aread(queries.sections, section)
    q.values(frame.size, "section", "ask for one section, or the figure")
    return await q.json({**q.heading(), "columns": list(frame.columns),
                         "rows": frame.to_numpy()})


ScanValue = Annotated[float | None, Query(allow_inf_nan=False, ge=-1e6, le=1e6, description="the scan value (the "
                                          "study's nearest one), as on every route")]
OldScan = Annotated[float | None, Query(allow_inf_nan=False, ge=-1e6, le=1e6, deprecated=True,
                                        description="deprecated: the old name of `value` on this route")]


def one_scan_value(value: ScanValue = None, scan: OldScan = None) -> tuple[str, float]:
    """(the query field given, the scan value): `value`, or `scan`, its old name here."""
    if value is not None and scan is not None:
        raise unprocessable(["query", "scan"], "the old name of `value`: give one of them")
    if value is None and scan is None:
        raise HTTPException(status_code=422, detail=[{"loc": ["query", "value"], "msg": "Field required",
                                                      "type": "missing"}])
    return ("value", value) if value is not None else ("scan", scan)  # type: ignore[return-value]


@router.get("/trajectory", summary="One stored cell: its stored class and evidence, every state coordinate over "
            "time on its stored attractor (drawn from its stored final state), the spectrum of one coordinate, "
            "optionally its transient replayed from t = 0")
async def trajectory(q: Ask, at: Annotated[tuple[str, float], Depends(one_scan_value)], x: Finite, y: Finite,
                     pub: Publication,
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
                     value2: Value2 = None, format: Format = "json", dpi: Dpi = 150):
    field, scan = at
    limit = q.settings.max_trajectory_points
    points = limit if max_points is None else max_points
    if points > limit:
        raise unprocessable(["query", "max_points"], f"at most {limit} points "
                            "(operator setting PGT_MAX_TRAJECTORY_POINTS); longer series are decimated to it")

    def check(q: Asked) -> None:
        q.on_grid(**{field: scan, "x": x, "y": y}, value2=value2)
        steps = limits.trajectory_steps(q.spec, periods, scan, transient, study=q.typed.study,
                                        index=q.point_index(scan))
        if steps > q.settings.max_trajectory_steps:
            raise unprocessable(["query", "periods"], f"worst case {steps} RK4 steps (the periods drawn, and the "
                                f"replayed transient if asked for); at most {q.settings.max_trajectory_steps} "
                                "(PGT_MAX_TRAJECTORY_STEPS)")

    if format in plots.FORMATS:
        return await q.figure(("trajectory", scan, value2, x, y, periods, transient, coord, points), format, dpi,
                              pub, lambda q: f"trajectory{q.at2()}", render.trajectory, scan, x, y, periods, transient,
                              output(format, dpi, pub), coord, points, SCAN_INDEX, check=check)
    await q.context(check)
    # integrated and encoded in a render process: the bytes come back
    return await q.json(await q.draw(render.trajectory, scan, x, y, periods, transient, None, coord, points,
                                     q.scan_index(scan)))


@router.get("/lifetime", summary="Transient-lifetime map: how long each initial value wanders before capture")
async def lifetime(q: Ask, value: Finite, pub: Publication, value2: Value2 = None, format: DataFormat = "json",
                   dpi: Dpi = 150):
    check = grid_only(value, "lifetime map", value2)
    if format in plots.FORMATS:
        return await q.figure(("lifetime", value, value2), format, dpi, pub, lambda q: f"lifetime{q.at2()}",
                              render.lifetime_plot,
                              value, output(format, dpi, pub), check=check)
    await q.context(check)
    _, nx, ny = q.typed.spec.shape
    if format == "json":
        q.values(2 * nx * ny, "format", "take the map as format=netcdf or png")
    times = await q.aread(queries.lifetime_map, value, pending=True)
    if format == "netcdf":
        return await q.netcdf(lambda _: times, f"lifetime-{value:g}{q.at2()}")
    xd, yd = times.dims
    name = q.spec["scan"]["name"]
    return await q.json({**q.heading(), "scan": float(times[name]), "x_name": xd, "y_name": yd,
                         "x": times[xd].values, "y": times[yd].values, "transient_periods": times.values,
                         "captured": json.loads(times.attrs["captured_json"])})
