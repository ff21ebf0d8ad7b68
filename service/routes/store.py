"""The study's store over HTTP (read-only Zarr files, for xarray.open_zarr) and exports."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, Response
from fastapi.responses import FileResponse

from worker import queries

from ..deps import Auth, RegistryDep, SettingsDep, netcdf_file, reading, store_of, unprocessable

router = APIRouter(prefix="/studies/{study_id}", tags=["store"], dependencies=[Auth])


# longest key a store object can have: a name the file system refuses (ENAMETOOLONG, a NUL
# byte) is a 422 for the path, not an OSError from deep in the lookup
MAX_NAME_BYTES, MAX_PATH_BYTES = 255, 1024


def _key_or_422(path: str) -> None:
    raw = path.encode("utf-8", "surrogateescape")
    if "\x00" in path:
        raise unprocessable(["path", "path"], "a store key has no NUL byte")
    if len(raw) > MAX_PATH_BYTES or any(len(part.encode("utf-8", "surrogateescape")) > MAX_NAME_BYTES
                                        for part in path.split("/")):
        raise unprocessable(["path", "path"], f"a store key has names of at most {MAX_NAME_BYTES} bytes and "
                            f"{MAX_PATH_BYTES} bytes in all")


@router.get("/zarr/{path:path}", summary="A file of the study's Zarr store (xarray.open_zarr over HTTP)")
def zarr_file(study_id: str, path: str, registry: RegistryDep, settings: SettingsDep) -> Response:
    _key_or_422(path)
    url = store_of(registry, settings, study_id)
    if not settings.local_stores:  # an object store: relayed, keys confined by read_key
        try:
            data = settings.store(study_id).read_key(path)
        except (FileNotFoundError, IsADirectoryError):
            raise HTTPException(status_code=404, detail="not in the store") from None
        return Response(content=data, media_type="application/octet-stream")
    root = Path(url).resolve()
    try:
        target = (root / path).resolve()
        found = (root in target.parents or target == root) and target.is_file()
    except (OSError, ValueError):  # what the file system still refuses: nothing of the store
        found = False
    if not found:
        raise HTTPException(status_code=404, detail="not in the store")
    return FileResponse(target, media_type="application/octet-stream")


@router.get("/export", summary="Data to take away: the whole study as NetCDF, or the catalogue / events as CSV "
            "or NetCDF")
def export(study_id: str, registry: RegistryDep, settings: SettingsDep,
           format: Annotated[str, Query(pattern="^(csv|netcdf)$", description="csv (a table) or netcdf "
                                        "(NetCDF-4, open with xarray.open_dataset)")] = "csv",
           table: Annotated[str | None, Query(pattern="^(dataset|catalogue|events|escapes)$", description="dataset "
                                              "(the whole study, netcdf only), catalogue, events or escapes (escape "
                                              "rates per scan value; netcdf adds the survival curves); default: "
                                              "catalogue for csv, dataset for netcdf")] = None,
           variables: Annotated[str | None, Query(max_length=2000, description="netcdf: comma-separated "
                                                  "variables to include (with their coordinates), e.g. "
                                                  "label,motion,period; default all")] = None) -> Response:
    """NetCDF: the study in the view every reader gets (dimensions named after what they hold:
    the scanned parameter, the grid's state coordinates; attrs readable by any NetCDF tool,
    the spec as JSON in `spec_json`); docs/campaign.md, "Store format and views"."""
    table = table or ("dataset" if format == "netcdf" else "catalogue")
    if format == "csv" and table == "dataset":
        raise unprocessable(["query", "table"], "the whole dataset is exported as format=netcdf; "
                            "csv tables: catalogue, events or escapes")
    if variables is not None and format != "netcdf":
        raise unprocessable(["query", "variables"], "variables selects from a netcdf export (format=netcdf)")
    store = store_of(registry, settings, study_id)
    if format == "netcdf":
        ds = reading(queries.dataset, store)
        if table != "dataset":
            ds = queries.table_view(ds, table)
        if variables is not None:
            names = [v.strip() for v in variables.split(",") if v.strip()]
            unknown = [v for v in names if v not in ds.variables]
            if unknown or not names:
                raise unprocessable(["query", "variables"], f"not in the study: {', '.join(unknown) or '(none given)'}"
                                    f" (variables: {', '.join(sorted(ds.data_vars))})")
            ds = ds[names]
        return netcdf_file(settings, lambda: ds, f"{study_id}-{table}.nc", field=("query", "variables"))

    def frame():
        ds = queries.open_study(store)
        if table == "events":
            return queries.events(ds, include_basin_changes=True)
        if table == "escapes":
            return queries.escape_rates(ds)
        return queries.catalogue_table(ds)

    buf = io.StringIO()
    reading(frame).to_csv(buf, index=False)
    return Response(buf.getvalue(), media_type="text/csv",
                    headers={"Content-Disposition": f'attachment; filename="{study_id}-{table}.csv"'})
