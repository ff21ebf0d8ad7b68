"""The names a study's data goes by outside its store: the view every reader gets.

The store keeps generic dimension names (`scan`, `x`, `y`) because its writers are generic
over the spec; a researcher's data should say what it holds. `named(ds)` renames the scan
dimension after the scanned parameter (`omega`, `eps`, `F`, ...) and the grid axes after
their state coordinates (`x_s1`, `v_s1`, ...), gives `record`, `state`, `attractor`,
`event`, ... coordinates, and makes every attribute storable in NetCDF (`ds.to_netcdf()`).
The queries (worker) and the client's `open` (over HTTP) apply the same function, so
names agree wherever the data comes from. Pure xarray: api imports nothing of the project.

Attributes, NetCDF-safe (`safe_attrs`): strings and numbers stay; a bool becomes 0/1; None
is dropped; a mapping, a list of non-numbers or anything nested becomes JSON text under
`<name>_json` (the spec: `spec_json`, read it back with `json.loads(ds.attrs["spec_json"])`).
"""

from __future__ import annotations

import json
import math
from numbers import Number
from typing import Any

import numpy as np
import xarray as xr

from .vocabulary import RESERVED_LABELS, STATE_COORDS

STORE_AXES = ("scan", "x", "y")  # the store's dimension names of a cell
VIEW_ATTR = "pgt_view"  # marks a dataset already renamed (named() is idempotent)


def jsonable(value: Any) -> Any:
    """Plain JSON types with NaN/inf as null (strict JSON for every reader, not only Python)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(float(value)) else None
    return value


def safe_attrs(attrs: dict) -> dict:
    """Attributes NetCDF can store (see the module docstring for the rule)."""
    out: dict[str, Any] = {}
    for key, value in attrs.items():
        if value is None:
            continue
        if isinstance(value, (bool, np.bool_)):
            out[key] = int(value)
        elif isinstance(value, (str, Number, np.number)):
            out[key] = value
        elif isinstance(value, (list, tuple, np.ndarray)) and len(value) and all(
                isinstance(v, (Number, np.number)) and not isinstance(v, (bool, np.bool_)) for v in value):
            out[key] = np.asarray(value)
        else:
            out[key if key.endswith("_json") else f"{key}_json"] = json.dumps(jsonable(value))
    return out


def decoded_attrs(attrs: dict) -> dict:
    """The inverse of `safe_attrs` for JSON text: `<name>_json` read back as `<name>` (the
    spec, code tables); other attributes as they are."""
    out = dict(attrs)
    for key, value in attrs.items():
        if key.endswith("_json") and isinstance(value, str):
            try:
                out[key[: -len("_json")]] = json.loads(value)
            except ValueError:
                pass
    return out


def axis_names(obj: xr.Dataset | xr.DataArray) -> dict[str, str]:
    """Store axis -> the name it goes by: from `dimensions_json` where the dataset says
    (a view, a store of format 4), else the axis coordinate's `long_name`, which older
    stores write from the spec (scan.name; grid coord + planet 1: x_s1)."""
    if isinstance(obj.attrs.get("dimensions_json"), str):
        return {str(k): str(v) for k, v in json.loads(obj.attrs["dimensions_json"]).items()}
    names = {}
    for axis in STORE_AXES:
        if axis in obj.coords and obj.coords[axis].attrs.get("long_name"):
            names[axis] = str(obj.coords[axis].attrs["long_name"])
    return names


def named_array(da: xr.DataArray, names: dict[str, str] | None = None) -> xr.DataArray:
    """A DataArray cut from the store, with the view's names and NetCDF-safe attrs."""
    names = axis_names(da) if names is None else names
    rename = {k: v for k, v in names.items() if k in da.coords or k in da.dims}
    out = da.rename(rename) if rename else da
    out.attrs = safe_attrs(out.attrs)
    for c in out.coords.values():
        c.attrs = safe_attrs(c.attrs)
    return out


def named(ds: xr.Dataset) -> xr.Dataset:
    """The user-facing view of a study store opened with xarray (lazy stays lazy). A store
    of format 4 is written in these names already: this adds only the derived coordinates."""
    ds = ds.copy()  # attrs are edited below; the caller's dataset stays as it was
    names = axis_names(ds)
    scan = names.get("scan", "scan")
    ds = ds.rename({k: v for k, v in names.items() if k != v and (k in ds.dims or k in ds.coords)})
    coords: dict[str, Any] = {}
    index = {"record": "recorded forcing period after the transient (t = k T)",
             "point": "point of the attractor's cycle or cloud",
             "multiplier": "Floquet multiplier, by decreasing modulus",
             "section": "crossing of a section, in time order", "attractor": "row of the attractor catalogue",
             "event": "row of the event table"}
    for dim, long_name in index.items():
        if dim in ds.dims and dim not in ds.coords:
            coords[dim] = (dim, np.arange(ds.sizes[dim]), {"long_name": long_name})
    if "state" in ds.dims and "state" not in ds.coords and ds.sizes["state"] % 4 == 0:
        n = ds.sizes["state"] // 4
        coords["state"] = ("state", [f"{c}{i + 1}" for c in STATE_COORDS for i in range(n)],
                           {"long_name": "state coordinate"})
    ds = ds.assign_coords(coords)
    values = ds[scan].values if scan in ds.coords else None
    plain_axes = scan_axes(ds)
    along = [scan] if plain_axes is None else list(plain_axes["axes"])  # what a table row's scan index gives
    for table in ("attractor", "event"):
        at = f"{table}_scan"
        if at in ds and values is not None:
            k = np.asarray(ds[at].values, dtype=int)
            for name in along:
                ds = ds.assign_coords({f"{table}_{name}": (table, ds[name].values[k] if len(k) else np.zeros(0),
                                                           {**ds[name].attrs,
                                                            "long_name": f"{name} of the {table}"})})
            ds = ds.set_coords(at)
            ds[at].attrs.setdefault("long_name", f"index of the {table}'s {scan} value")
    if "attractor_label" in ds:
        ds = ds.set_coords("attractor_label")
    plain = decoded_attrs(ds.attrs)
    for table, variables in (("motion_codes", ("motion", "attractor_motion")), ("reason_codes", ("reason",)),
                             ("fate_codes", ("fate",))):
        codes = plain.get(table)
        for var in variables:
            if isinstance(codes, dict) and var in ds:
                ds[var].attrs.update(flags({**{int(k): v for k, v in codes.items()}, -1: RESERVED_LABELS[-1]}))
    if "label" in ds:
        ds["label"].attrs.update(flags(RESERVED_LABELS))
    for v in ds.variables.values():
        v.attrs = safe_attrs(v.attrs)
    ds.attrs = {**safe_attrs(ds.attrs), VIEW_ATTR: 1,
                "dimensions_json": json.dumps(names)}
    return ds if plain_axes is None else _cube(ds, plain_axes)


def scan_axes(ds: xr.Dataset) -> dict | None:
    """A two-parameter map's scan layout from its attrs: {"point": the store's flattened
    dimension, "axes": [first, second], "sizes": [n1, n2]}; None for a one-axis study."""
    text = ds.attrs.get("scan_axes_json")
    return json.loads(text) if isinstance(text, str) else None


def _cube(ds: xr.Dataset, layout: dict) -> xr.Dataset:
    """The flattened scan dimension of a two-parameter map unstacked into its two axes:
    (scan2, scan, ...) per variable, scan2-major as the store orders its points (reshapes,
    lazy arrays stay lazy)."""
    point = layout["point"]
    first, second = layout["axes"]
    n1, n2 = layout["sizes"]
    if point not in ds.dims:
        return ds
    axes = {first: ds[first].values[:n1], second: ds[second].values[::n1]}
    variables = {}
    for name, var in ds.variables.items():
        if name in (point, first, second):
            continue
        if point in var.dims:
            i = var.dims.index(point)
            data = var.data.reshape(var.shape[:i] + (n2, n1) + var.shape[i + 1:])
            var = xr.Variable(var.dims[:i] + (second, first) + var.dims[i + 1:], data, var.attrs)
        variables[name] = var
    coords = [c for c in ds.coords if c in variables]
    out = xr.Dataset({k: v for k, v in variables.items() if k not in coords}, attrs=ds.attrs)
    out = out.assign_coords({c: variables[c] for c in coords})
    return out.assign_coords({name: (name, values, ds[name].attrs) for name, values in axes.items()})


def _flat(ds: xr.Dataset, layout: dict) -> xr.Dataset:
    """The inverse of `_cube`: the two scan axes stacked back into the flattened dimension."""
    point = layout["point"]
    first, second = layout["axes"]
    if first not in ds.dims or second not in ds.dims:
        return ds
    n1, n2 = ds.sizes[first], ds.sizes[second]
    variables = {}
    for name, var in ds.variables.items():
        if name in (first, second):
            continue
        if second in var.dims and first in var.dims:
            var = var.transpose(second, first, *[d for d in var.dims if d not in (first, second)])
            var = xr.Variable((point,) + var.dims[2:], var.data.reshape((n2 * n1,) + var.shape[2:]), var.attrs)
        variables[name] = var
    coords = [c for c in ds.coords if c in variables]
    out = xr.Dataset({k: v for k, v in variables.items() if k not in coords}, attrs=ds.attrs)
    out = out.assign_coords({c: variables[c] for c in coords})
    return out.assign_coords({point: (point, np.arange(n1 * n2, dtype=float)),
                              first: (point, np.tile(ds[first].values, n2), ds[first].attrs),
                              second: (point, np.repeat(ds[second].values, n1), ds[second].attrs)})


def flags(codes: dict) -> dict:
    """CF `flag_values` / `flag_meanings` for a code table {code: name}."""
    items = sorted((int(k), str(v).replace(" ", "_").replace("-", "_")) for k, v in codes.items())
    return {"flag_values": np.array([k for k, _ in items], dtype=np.int32),
            "flag_meanings": " ".join(v for _, v in items)}


def unnamed(ds: xr.Dataset) -> xr.Dataset:
    """A view back in the store's axis names (for code written against the store: the
    queries accept either). Data and the view's extra coordinates stay as they are."""
    if not ds.attrs.get(VIEW_ATTR):
        return ds
    layout = scan_axes(ds)
    if layout is not None:
        ds = _flat(ds, layout)
    names = json.loads(ds.attrs.get("dimensions_json", "{}"))
    ds = ds.rename({v: k for k, v in names.items() if k != v and (v in ds.dims or v in ds.coords)})
    ds.attrs = decoded_attrs({k: v for k, v in ds.attrs.items() if k != VIEW_ATTR})
    return ds
