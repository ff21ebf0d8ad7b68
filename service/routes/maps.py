"""Results of a study beyond one scan: the two-parameter map (spec scan2), the continued
periodic-orbit branches (spec orbit_continuation) and the escape rates of transient chaos:
JSON, NetCDF and figures, each route the skeleton of service.routes.answer and what it asks
(as service.routes.queries)."""

from __future__ import annotations

import json
from typing import Annotated, Callable

from fastapi import APIRouter, Depends, HTTPException, Query
from starlette.concurrency import run_in_threadpool

import figures as plots
from worker import queries

from .. import render
from ..deps import Auth, OptFinite, clean, netcdf_file, reading, unprocessable
from .answer import Ask, Asked, Dpi, Publication, known_parameters, output
from .queries import DataFormat, Value2, along

router = APIRouter(prefix="/studies/{study_id}", tags=["queries"], dependencies=[Auth, Depends(known_parameters)])


@router.get("/escape-rates", summary="Escape rate from the chaotic set per scan value (transient chaos)")
async def escape_rates(q: Ask, pub: Publication, value2: Value2 = None, format: DataFormat = "json", dpi: Dpi = 150):
    """kappa per period with its standard error (or a 95 % bound without an escape), the
    escapes and cell-periods it rests on, the cells left chaotic transients, and the
    Kaplan-Meier survival curve; a figure draws the survival curves with their fits."""
    if format in plots.FORMATS:
        return await q.figure(("survival", value2), format, dpi, pub, lambda q: f"survival{q.at2()}",
                              render.survival_plot, output(format, dpi, pub), check=along(value2))
    await q.context(along(value2))
    if format == "netcdf":
        return await q.netcdf(queries.survival, f"survival{q.at2()}")
    frame = await q.aread(queries.escape_rates)
    if frame.empty:
        raise HTTPException(status_code=409, detail="the study is not labelled yet: escape rates come with it")
    curves = await q.aread(lambda ds: queries.survival(ds).load())
    return await q.json({**q.heading(), "columns": list(frame.columns),
                         "rows": frame.to_numpy(), "survival_time": curves["survival_time"].values,
                         "survival": curves.values})


MapView = Annotated[str, Query(pattern="^(response|coexistence|dsr)$", description="response: the class of each "
                               "initial value's response (period n, quasi-periodic, chaotic, unbounded, undetermined) "
                               "over the two parameters; coexistence: the number of coexisting responses per "
                               "parameter point; dsr: the DSR of each initial value")]


def map_check(view: str, x: float | None, y: float | None) -> Callable[[Asked], None]:
    def check(q: Asked) -> None:
        s = q.typed.spec
        if s.scan2 is None:
            raise HTTPException(status_code=409, detail=f"study {q.study_id} has one scan axis: a map needs a spec "
                                "with scan2 (GET .../fractions, .../bifurcation show a one-axis study)")
        q.on_grid(x=x, y=y)
        _, nx, ny = s.shape
        panels = (1 if x is not None else nx) * (1 if y is not None else ny)
        if view != "coexistence" and panels > render.MAX_MAP_PANELS:
            raise unprocessable(["query", "x"], f"{panels} initial values are more panels than a figure takes "
                                f"({render.MAX_MAP_PANELS}): choose one with x and y")
    return check


@router.get("/map", summary="Two-parameter map (spec scan2): the response of each initial value, coexisting "
            "responses or DSR over both scan parameters")
async def parameter_map(q: Ask, pub: Publication, view: MapView = "response", x: OptFinite = None,
                        y: OptFinite = None, format: DataFormat = "json", dpi: Dpi = 150):
    check = map_check(view, x, y)
    if format in plots.FORMATS:
        return await q.figure(("map", view, x, y), format, dpi, pub,
                              lambda q: f"map-{view}-{q.spec['scan']['name']}-{q.spec['scan2']['name']}",
                              render.map_plot, view, x, y, output(format, dpi, pub), check=check)
    await q.context(check)
    if format == "json":
        n, nx, ny = q.typed.spec.shape
        q.values(3 * n * (1 if x is not None else nx) * (1 if y is not None else ny), "format",
                 "take one initial value (x and y), or the map as format=netcdf")
    m = await q.aread(queries.parameter_map, x, y, pending=True)
    first, second = m.attrs["scan"], m.attrs["scan2"]
    if format == "netcdf":
        return await q.netcdf(lambda _: m, f"map-{first}-{second}")
    xd, yd = m.response.dims[2:]
    codes = {int(k): plots.name_of_response(int(k)) for k in m.response.attrs["flag_values"]}
    return await q.json({
        "scan_name": first, "scan2_name": second, "scan": m[first].values, "scan2": m[second].values,
        "x_name": xd, "y_name": yd, "x": m[xd].values, "y": m[yd].values,
        "dims": list(m.response.dims), "response": m.response.values,
        "response_codes": {str(k): v for k, v in codes.items()},
        "colors": {str(k): plots.response_class_color(k) for k in codes},
        "label": m.label.values, "dsr": m.dsr.values, "n_attractors": m.n_attractors.values,
        "n_unbounded": m.n_unbounded.values, "n_undetermined": m.n_undetermined.values})


def continued(store: str) -> dict:
    """The orbit continuation of a store as JSON values."""
    ds = queries.orbit_continuation(store)
    evidence = json.loads(ds.attrs.get("bifurcation_evidence", "[]"))
    on = ds["point_branch"].values
    return {"status": ds.attrs.get("status", "ok"), "reason": ds.attrs.get("reason", ""),
            "parameter": list(ds.attrs.get("parameter", [])),
            "branches": [{"branch": b, "period": int(ds["branch_period"][b]), "parent": int(ds["branch_parent"][b]),
                          "stop": ds.attrs["branch_stop"][b], "value": ds["value"].values[on == b],
                          "stable": ds["stable"].values[on == b],
                          "spectral_radius": ds["spectral_radius"].values[on == b],
                          "x_s1": ds["cycle_x_s1"].values[on == b]}
                         for b in range(ds.sizes.get("branch", 0))],
            "bifurcations": [{"type": str(ds["bifurcation_type"].values[i]), "branch": int(ds["bifurcation_branch"][i]),
                              "value": float(ds["bifurcation_value"][i]),
                              "tolerance": float(ds["bifurcation_tolerance"][i]),
                              "state": ds["bifurcation_state"].values[i], "evidence": evidence[i]}
                             for i in range(ds.sizes.get("bifurcation", 0))],
            "curves": [{"type": str(ds["curve_type"].values[c]), "second": ds.attrs["curve_parameters"][c],
                        "value": ds["curve_value"].values[ds["curve_point_curve"].values == c],
                        "value2": ds["curve_value2"].values[ds["curve_point_curve"].values == c]}
                       for c in range(ds.sizes.get("curve", 0))],
            "failures": json.loads(ds.attrs.get("failures", "[]")),
            "tried": json.loads(ds.attrs.get("tried", "[]")),
            "duplicates": json.loads(ds.attrs.get("duplicates", "[]"))}


def has_continuation(q: Asked) -> None:
    if not q.spec.get("orbit_continuation"):
        raise unprocessable(["path", "study_id"], "this study has no orbit_continuation in its spec")


def drawable(q: Asked) -> None:
    """A continuation that found no branch has nothing to draw: its reason, not a figure of
    an empty axis (the JSON and NetCDF answer it with 200 and the reason)."""
    has_continuation(q)
    q._find_store()
    try:
        ds = queries.orbit_continuation(q.store)
    except queries.NotComputed as err:
        raise HTTPException(status_code=409, detail=str(err)) from None
    if not ds.sizes.get("branch", 0):  # no branch: no curve either (curves start on a branch's points)
        raise HTTPException(status_code=409, detail="the orbit continuation has no branch to draw: "
                            f"{ds.attrs.get('reason') or 'none was found'}")


@router.get("/orbit-continuation", summary="Continued periodic-orbit branches (stable and unstable), their located "
            "bifurcations and two-parameter curves (spec orbit_continuation)")
async def orbit_continuation(q: Ask, pub: Publication,
                             view: Annotated[str, Query(pattern="^(branches|curves)$", description="a figure's "
                                             "view: branches (on the grid's bifurcation diagram, with "
                                             "multipliers) or curves (two-parameter)")] = "branches",
                             y_range: Annotated[str, Query(pattern="^(branches|grid)$", description="view=branches: "
                                                "the top panel's y-range fitted to the continued branches (default) "
                                                "or to every grid point")] = "branches",
                             format: DataFormat = "json", dpi: Dpi = 150):
    if format in plots.FORMATS:
        return await q.figure(("orbit-continuation", view, y_range), format, dpi, pub,
                              lambda q: f"orbit-continuation-{view}", render.continuation_plot, view,
                              output(format, dpi, pub), y_range, check=drawable)
    await q.context(has_continuation)
    if format == "netcdf":
        return await run_in_threadpool(netcdf_file, q.settings, lambda: queries.orbit_continuation(q.store)
                                       .drop_vars(["bifurcation_type", "curve_type"]),
                                       f"{q.study_id}-orbit-continuation.nc")  # a group of its own: not `ds`
    return clean(await run_in_threadpool(reading, continued, q.store))
