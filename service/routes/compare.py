"""Two or more studies side by side: GET /compare?studies=A,B&what=fractions|bifurcation|basin.

Branch numbers belong to one study, so studies are compared by response class (P1, P2,
chaotic, unbounded, ...): the fractions of each class along the scan, the bifurcation
diagrams overlaid (colour: study), or for two studies on one grid the cells whose response
differs at one scan value. Everything is read from the stores (worker.queries). The studies
must scan one parameter (their ranges may differ) and, for a basin difference, share the
grid: otherwise 422 at `studies`; an unknown study is 404. A two-parameter map (spec scan2)
is compared by its slice of one fixed scan2 value (`value2`: one for every map, or one per
map in the order of `studies`), on its first parameter's real axis; a map without it, a
`value2` off a map's grid or one for studies that are not maps is a 422 at `value2`."""

from __future__ import annotations

from typing import Annotated

import json
import math

from fastapi import APIRouter, Depends, HTTPException, Query
from starlette.concurrency import run_in_threadpool

from api.spec import has_map
from worker import queries

from .. import render
from ..deps import (Auth, OptFinite, RegistryDep, RendererDep, SettingsDep, StoreUnreadable, clean, netcdf_file,
                    reading, record_or_404, store_of, unprocessable)
from .answer import Dpi, Publication, as_figure, figure_key, known_parameters, output

router = APIRouter(tags=["queries"], dependencies=[Auth, Depends(known_parameters)])

Studies = Annotated[str, Query(max_length=1000, pattern=r"^[A-Za-z0-9_.-]+(,[A-Za-z0-9_.-]+)+$",
                               description="two or more study ids, comma-separated (two for what=basin)")]
What = Annotated[str, Query(pattern="^(fractions|bifurcation|basin)$", description="fractions: basin fractions by "
                            "response class; bifurcation: the diagrams overlaid; basin: the difference of two "
                            "basin maps at `value`")]
Value2s = Annotated[str | None, Query(max_length=1000, pattern=r"^[^,]+(,[^,]+)*$", description="a two-parameter "
                                     "map's (scan2) slice: its scan2 value, one for every map among `studies` or "
                                     "one per map in their order, comma-separated")]
MOST = 8


def _slices(specs: dict[str, dict], stores: dict[str, str], value2: str | None) -> dict[str, float]:
    """Each map's scan2 grid value of the slice compared (study id -> value2); 422 at value2."""
    maps = [sid for sid, s in specs.items() if s.get("scan2")]
    if not maps:
        if value2 is not None:
            raise unprocessable(["query", "value2"], "none of the studies is a two-parameter map (scan2): value2 "
                                "is the second parameter of a map's slice")
        return {}
    if value2 is None:
        raise unprocessable(["query", "value2"], "; ".join(
            f"{sid} is a two-parameter map ({specs[sid]['scan']['name']} x {specs[sid]['scan2']['name']})"
            for sid in maps) + f": give value2, the {specs[maps[0]]['scan2']['name']} of the slice along "
            f"{specs[maps[0]]['scan']['name']} compared (one for every map, or one per map)")
    try:
        values = [float(v) for v in value2.split(",")]
    except ValueError:
        raise unprocessable(["query", "value2"], f"{value2!r}: numbers, comma-separated") from None
    if not all(math.isfinite(v) for v in values):
        raise unprocessable(["query", "value2"], f"{value2!r}: finite numbers")
    if len(values) not in (1, len(maps)):
        raise unprocessable(["query", "value2"], f"{len(values)} values for {len(maps)} maps ({', '.join(maps)}): "
                            "one for every map, or one per map in the order of studies")
    out: dict[str, float] = {}
    for sid, v in zip(maps, values * len(maps) if len(values) == 1 else values):
        try:
            out[sid] = reading(queries.slice_index, stores[sid], v)[1]
        except queries.OutOfGrid as err:
            raise unprocessable(["query", "value2"], f"{sid}: {err.message}") from None
    return out


def _studies(registry, settings, studies: str, what: str,
             value2: str | None = None) -> tuple[dict[str, str], dict[str, dict], list, dict[str, float]]:
    ids = studies.split(",")
    if len(set(ids)) != len(ids):
        raise unprocessable(["query", "studies"], f"a study is named twice: {studies}")
    if len(ids) > MOST:
        raise unprocessable(["query", "studies"], f"at most {MOST} studies, got {len(ids)}")
    if what == "basin" and len(ids) != 2:
        raise unprocessable(["query", "studies"], f"a basin difference is of two studies, got {len(ids)}")
    records = {sid: record_or_404(registry, sid) for sid in ids}  # 404 before anything else is read
    specs = {sid: rec.spec for sid, rec in records.items()}
    scans = {sid: s["scan"]["name"] for sid, s in specs.items()}
    if len(set(scans.values())) > 1:
        raise unprocessable(["query", "studies"], "the studies scan different parameters ("
                            + ", ".join(f"{k}: {v}" for k, v in scans.items()) + "); a comparison needs one")
    if what == "basin":
        sampled = [sid for sid, s in specs.items() if not has_map(s)]
        if sampled:
            raise unprocessable(["query", "studies"], f"{', '.join(sampled)}: a sampled study has no basin map "
                                "over a grid")
    stores = {sid: store_of(registry, settings, sid) for sid in ids}
    return stores, specs, [(sid, rec.version) for sid, rec in records.items()], _slices(specs, stores, value2)


@router.get("/compare", summary="Compare studies: basin fractions or bifurcation diagrams overlaid, or the "
            "difference of two basin maps on one grid")
async def compare(studies: Studies, what: What, registry: RegistryDep, settings: SettingsDep, renderer: RendererDep,
                  pub: Publication, value: OptFinite = None, value2: Value2s = None,
                  coord: Annotated[str, Query(max_length=16, description="the Poincare coordinate of "
                                              "what=bifurcation")] = "x_s1",
                  format: Annotated[str, Query(pattern="^(json|png|svg|pdf|netcdf)$",
                                               description="json, netcdf (the comparison as xarray gives it) or a "
                                               "figure: png, svg or pdf")] = "png",
                  dpi: Dpi = 150,
                  labels: Annotated[str | None, Query(max_length=1000, description="the studies' names in a "
                                                      "figure's legend, comma-separated in the order of `studies` "
                                                      "(default: each spec's name, else the id's first 8 "
                                                      "characters)")] = None):
    stores, specs, versions, slices = await run_in_threadpool(_studies, registry, settings, studies, what, value2)
    legend = None
    if labels is not None:
        names = [n.strip() for n in labels.split(",")]
        if len(names) != len(stores) or not all(names) or len(set(names)) != len(names):
            raise unprocessable(["query", "labels"], f"{len(stores)} distinct non-empty names for {len(stores)} "
                                f"studies, got {labels!r}")
        legend = dict(zip(stores, names))
    if what == "basin" and value is None:
        raise unprocessable(["query", "value"], "a basin difference is at one scan value: value=...")
    if what == "bifurcation":
        for sid, s in specs.items():
            if coord not in s.get("store", {}).get("poincare_coords", ["x_s1", "v_s1"]):
                raise unprocessable(["query", "coord"], f"{coord} is not stored in {sid}")
    ids = list(stores)
    if format in ("json", "netcdf"):
        def read():
            sources = queries.on_slices(stores, slices)
            if what == "fractions":
                data = queries.compare_fractions(sources)
            elif what == "bifurcation":
                data = queries.compare_bifurcation(sources, coord)
            else:
                data = queries.basin_difference(sources[ids[0]], sources[ids[1]], value, names=(ids[0], ids[1]))
            if slices:  # which slice of each map was compared
                data.attrs["value2_json"] = json.dumps(slices)
            return data
        try:
            data = await run_in_threadpool(reading, read)
        except queries.NotComputed as err:
            raise HTTPException(status_code=409, detail=str(err)) from None
        if format == "netcdf":
            return await run_in_threadpool(netcdf_file, settings, lambda: data, f"compare-{what}-{'-'.join(ids)}.nc")
        return clean(data.to_dict(data="list"))
    key = ("compare", what, tuple(versions), value, tuple(slices.items()), coord, labels,
           *figure_key(format, dpi, pub))
    try:
        figure = await renderer.run(key, render.compare_plot, stores, specs, what, value, coord,
                                    output(format, dpi, pub), legend, slices)
    except render.RenderFailed as err:
        if "NotComputed" in str(err):
            raise HTTPException(status_code=409, detail=str(err)) from None
        raise StoreUnreadable(str(err)) from err
    return as_figure(format, figure, f"compare-{what}-{'-'.join(ids)}")
