"""Two-parameter maps: the response of every initial value over the plane of a study with
`scan2`, and the continuation's curves in that plane."""

from __future__ import annotations

import json

import numpy as np
import xarray as xr

from api import views

from pgtcore.vocabulary import NOT_COMPUTED_LABEL, RESPONSE_NAMES, RESPONSE_OF_MOTION, TRANSIENT_RESPONSE, Motion, name_of_response

from .common import NotComputed, nearest_index, open_study
from .continuation import orbit_continuation


# A study with a second scan axis (spec `scan2`) is stored along one flattened scan dimension
# (scan2-major) and viewed as a cube (scan2, scan, x, y): api.views.named. The map is read
# from that cube as stored; nothing is recomputed.

# The class of a cell's response drawn on a map: period n >= 1 as itself, the others by the
# vocabulary's response codes (-1 not computed, -2 unbounded, -3 undetermined, -4
# quasi-periodic, -5 chaotic); a map's cell is never on a transient set's label, so that
# code is not among a map's flags
RESPONSE_CODES = {c: name for c, name in RESPONSE_NAMES.items() if c != TRANSIENT_RESPONSE}
MAP_VIEWS = ("response", "coexistence", "dsr")


class NotAMap(LookupError):
    """The study has one scan axis: it has no two-parameter map (the service answers 409)."""


def response_codes(motion: np.ndarray, period: np.ndarray) -> np.ndarray:
    """Per cell: its period n (periodic), or -4 quasi-periodic, -5 chaotic, -2 unbounded,
    -3 undetermined, -1 not computed (RESPONSE_CODES, pgtcore.vocabulary.response_code)."""
    motion = np.asarray(motion)
    code = np.full(motion.shape, NOT_COMPUTED_LABEL, dtype=np.int16)
    for m, c in RESPONSE_OF_MOTION.items():
        code[motion == m] = c
    periodic = motion == Motion.PERIODIC
    code[periodic] = np.asarray(period)[periodic]
    return code


def parameter_map(store: str | xr.Dataset, x: float | None = None, y: float | None = None) -> xr.Dataset:
    """The two-parameter map of a study with `scan2`, dims (scan2, scan, x, y) in the view's
    names (e.g. eps, omega, x_s1, v_s1), or without x/y where they are given (the nearest
    initial value): per cell `response` (RESPONSE_CODES, CF flags), `label`, `motion`,
    `period`, `dsr`; per parameter point `n_attractors` (distinct attractors the initial
    values reach: coexisting responses), `n_unbounded`, `n_undetermined` and `n_computed`
    (cells). Raises NotAMap for a one-axis study, NotComputed before any cell is done."""
    flat = open_study(store)
    layout = views.scan_axes(flat)
    if layout is None:
        raise NotAMap("this study has one scan axis: its spec has no scan2 (the map of a two-parameter study)")
    cube = views.named(flat)
    first, second = layout["axes"]
    names = views.axis_names(flat)
    xd, yd = names["x"], names["y"]
    cells = cube[["motion", "period", "label", "dsr"]]
    xv, yv = cube[xd].values, cube[yd].values
    if x is not None:
        cells = cells.isel({xd: [nearest_index(xv, x, "x")]})
    if y is not None:
        cells = cells.isel({yd: [nearest_index(yv, y, "y")]})
    cells = cells.load()
    if not (cells.motion.values >= 0).any():
        raise NotComputed("no cell of the map is computed yet")
    code = response_codes(cells.motion.values, cells.period.values)
    out = cells.assign(response=(cells.motion.dims, code, {
        "long_name": "response of the initial value: period n (n >= 1), or a reserved code",
        **views.flags({**RESPONSE_CODES, **{int(p): name_of_response(p) for p in np.unique(code[code > 0])}})}))
    per_point = cube[[v for v in ("n_attractors", "n_unbounded", "n_undetermined", "n_computed") if v in cube]].load()
    out = out.assign({name: per_point[name] for name in per_point.data_vars})
    out["n_attractors"].attrs["long_name"] = "distinct attractors the initial values reach (coexisting responses)"
    out.attrs = {**{k: v for k, v in cube.attrs.items() if k in ("title", "Conventions", "source", "spec_json",
                                                                 "dimensions_json", "scan_axes_json", "pgt_view")},
                 "scan": first, "scan2": second}
    return out


def map_curves(store: str, scan: str, scan2: str, targets2: tuple[str, ...]) -> list[dict]:
    """The study's own two-parameter curves from its orbit continuation (fold, period
    doubling, ... in the plane of the first scan parameter and a second one) that lie in
    the map's plane: the second parameter is scan2 (or sets what scan2 sets). Empty where
    the study has none."""
    try:
        ds = orbit_continuation(store)
    except NotComputed:
        return []
    seconds = list(ds.attrs.get("curve_parameters", []))
    out = []
    for c in range(ds.sizes.get("curve", 0)):
        second = seconds[c].split("/") if c < len(seconds) else []
        if second != [scan2] and tuple(second) != tuple(targets2):
            continue
        on = ds["curve_point_curve"].values == c
        out.append({"type": str(ds["curve_type"].values[c]), scan: ds["curve_value"].values[on],
                    scan2: ds["curve_value2"].values[on]})
    return out


# A slice of fixed scan2 is a one-axis study of its own: the first scan with the second
# parameter fixed at the slice's grid value. `map_slice` cuts it from the store (selection
# only: every stored value as it is), so that every view along the scan (fractions, branches,
# events, the bifurcation diagram, rates, sections, survival) and every view at one point
# (basin, catalogue, trajectory) reads it as it reads a one-axis study, on the real axis.
SLICE_TABLES = (("attractor", "attractor_scan"), ("event", "event_scan"), ("fate_set", "fate_set_scan"),
                ("fate_exit", "fate_exit_scan"))


def slice_spec(spec: dict, value2: float) -> dict:
    """The one-axis spec of the slice at scan2 = `value2` (a grid value): scan2 dropped, its
    targets fixed in params."""
    out = {k: v for k, v in spec.items() if k != "scan2"}
    second = spec["scan2"]
    from api.spec import ScanSpec

    targets = ScanSpec.model_validate(second).targets
    out["params"] = {**(spec.get("params") or {}), **{t: float(value2) for t in targets}}
    return out


def slice_index(store: str | xr.Dataset, value2: float) -> tuple[int, float]:
    """(the slice nearest `value2`, its scan2 grid value); OutOfGrid (field value2) off the grid."""
    flat = open_study(store)
    layout = views.scan_axes(flat)
    if layout is None:
        raise NotAMap("this study has one scan axis: value2 (a scan2 value) is for a two-parameter map")
    n1 = layout["sizes"][0]
    second = flat[layout["axes"][1]].values[::n1]
    j = nearest_index(second, value2, "value2")
    return j, float(second[j])


def map_slice(store: str | xr.Dataset, value2: float) -> xr.Dataset:
    """The slice of fixed scan2 nearest `value2` as a one-axis study store (generic axes:
    dims scan, x, y; `scan` holds the first parameter's values, scan2 a scalar coordinate;
    the tables' rows of the slice, their scan indices within it; the spec the slice's own,
    `slice_spec`). OutOfGrid at `value2` off the grid, NotAMap for a one-axis study."""
    flat = open_study(store)
    j, at = slice_index(flat, value2)
    layout = views.scan_axes(flat)
    assert layout is not None
    first, second = layout["axes"]
    n1 = layout["sizes"][0]
    lo, hi = j * n1, (j + 1) * n1
    out = flat.isel(scan=slice(lo, hi))
    sets = None
    for table, column in SLICE_TABLES:
        if column not in out:
            continue
        k = out[column].values
        rows = np.flatnonzero((k >= lo) & (k < hi))
        if table == "fate_set":
            sets = rows
        out = out.isel({table: rows})
        out[column] = out[column] - np.int32(lo)
        if table in out.coords:
            out = out.assign_coords({table: np.arange(len(rows), dtype=out[table].dtype)})
    if sets is not None and "fate_exit_set" in out:  # an exit's row of its set, in the slice's rows
        where = np.full(max(int(sets.max()) + 1 if len(sets) else 0, 1), -1, dtype=np.int32)
        where[sets] = np.arange(len(sets), dtype=np.int32)
        out["fate_exit_set"] = ("fate_exit", where[out.fate_exit_set.values])
    values = out[first].values
    out = out.drop_vars([first, second]).assign_coords(scan=("scan", values, out["scan"].attrs))
    out = out.assign_coords({second: ((), at, flat[second].attrs)})
    spec = slice_spec(flat.attrs["spec"], at)
    names = {**views.axis_names(flat), "scan": first}
    drop = {"scan_axes", "scan_axes_json", "scan2_targets", "scan2_targets_json"}
    out.attrs = {**{k: v for k, v in flat.attrs.items() if k not in drop}, "spec": spec,
                 "spec_json": json.dumps(spec), "dimensions": names, "dimensions_json": json.dumps(names),
                 "map_slice_json": json.dumps({"scan2": second, "value2": at, "index": j})}
    return out
