"""Take-away files: a view as NetCDF-4, a table of a view as a Dataset."""

from __future__ import annotations

import xarray as xr

from api import views

from .fates import ESCAPE_COLUMNS


NETCDF_ENGINE = "h5netcdf"  # netCDF-4: 64-bit integers, strings and compression (scipy's netCDF-3 has none)


def write_netcdf(obj: xr.Dataset | xr.DataArray, path: str) -> None:
    """A view (`dataset`, `basin`, `bifurcation`, ...) as a NetCDF-4 file, chunk by chunk
    for a lazy dataset (memory stays bounded whatever the study's size).

    The chunks are read in this process, whatever dask's default scheduler: in the service
    that is the study cluster's client, and shipping every chunk through the workers made a
    384-cell export take 6 s instead of 0.8 s (and took the workers from the studies)."""
    import dask

    ds = obj.to_dataset(promote_attrs=True) if isinstance(obj, xr.DataArray) else obj
    ds = ds.copy()
    encoding = {}
    for name, var in ds.variables.items():
        var.encoding = {}  # the store's zarr codecs and chunking mean nothing to NetCDF
        if var.ndim and var.dtype.kind in "fiub" and var.size > 1:
            encoding[name] = {"zlib": True, "complevel": 4}
    with dask.config.set(scheduler="synchronous"):
        ds.to_netcdf(path, engine=NETCDF_ENGINE, encoding=encoding)


def table_view(ds: xr.Dataset, table: str) -> xr.Dataset:
    """The catalogue (`attractor` dim), events (`event` dim) or escape rates (per scan value,
    with the survival curves) of a view as a Dataset."""
    if table == "escapes":
        return ds[[n for n in (*ESCAPE_COLUMNS, "survival") if n in ds]]
    dim = {"catalogue": "attractor", "events": "event"}[table]
    keep = [n for n, v in ds.data_vars.items() if v.dims[:1] == (dim,)]
    out = ds[keep]  # with the coordinates of those variables' dims
    if views.scan_axes(ds) is not None:
        # a map's row has both values (attractor_eps, attractor_omega, ...); its index into the
        # store's flattened scan_point addresses no axis of the file
        out = out.drop_vars([f"{dim}_scan"], errors="ignore")
    return out
