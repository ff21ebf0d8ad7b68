"""The study's store over HTTP (read-only Zarr files, for xarray.open_zarr) and exports."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Annotated

from fastapi import APIRouter, HTTPException, Query, Response
from fastapi.responses import FileResponse

from worker import queries

from ..deps import Auth, RegistryDep, SettingsDep, reading, store_of

router = APIRouter(prefix="/studies/{study_id}", tags=["store"], dependencies=[Auth])


@router.get("/zarr/{path:path}", summary="A file of the study's Zarr store (xarray.open_zarr over HTTP)")
def zarr_file(study_id: str, path: str, registry: RegistryDep, settings: SettingsDep) -> Response:
    url = store_of(registry, settings, study_id)
    if not settings.local_stores:  # an object store: relayed, keys confined by read_key
        try:
            data = settings.store(study_id).read_key(path)
        except (FileNotFoundError, IsADirectoryError):
            raise HTTPException(status_code=404, detail="not in the store") from None
        return Response(content=data, media_type="application/octet-stream")
    root = Path(url).resolve()
    target = (root / path).resolve()
    if root not in target.parents and target != root or not target.is_file():
        raise HTTPException(status_code=404, detail="not in the store")
    return FileResponse(target, media_type="application/octet-stream")


@router.get("/export", summary="Tables to take away: the attractor catalogue or the events as CSV")
def export(study_id: str, registry: RegistryDep, settings: SettingsDep,
           table: Annotated[str, Query(pattern="^(catalogue|events)$")] = "catalogue") -> Response:
    store = store_of(registry, settings, study_id)

    def frame():
        ds = queries.open_study(store)
        if table == "events":
            return queries.events(ds, include_basin_changes=True)
        return queries.catalogue_table(ds)

    buf = io.StringIO()
    reading(frame).to_csv(buf, index=False)
    return Response(buf.getvalue(), media_type="text/csv",
                    headers={"Content-Disposition": f'attachment; filename="{study_id}-{table}.csv"'})
