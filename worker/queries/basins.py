"""Slices at one scan value over the initial values: the basin map (labelled, or labelled on
the fly while the study runs), the sampled initial states of a basin, the lifetime map."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import xarray as xr

from api import views

from pgtcore.vocabulary import attractor_name

from .catalogues import catalogue
from .common import NotComputed, OutOfGrid, branch_at, branch_of_labels, nearest_index, open_study
from .fates import fate_sets


def basin(store: str | xr.Dataset, value: float, index: int | None = None) -> xr.DataArray:
    """Attractor labels over the initial-value grid at the scan value nearest `value`
    (raises OutOfGrid beyond the scan, NotComputed where no cell of that value is done);
    `index`: that scan value's index in the store, where the caller resolved it already (the
    service's request did: `value` is then not resolved again).

    Dims: the grid's coordinates (e.g. x_s1, v_s1), the scan value as a scalar coordinate
    named after the scanned parameter; attrs `catalogue_json` (the attractors at this
    value, JSON records) and `partial` (1: labelled on the fly, the study is running)."""
    ds = open_study(store)
    k = nearest_index(ds.scan.values, value, "value") if index is None else int(index)
    labels = ds.label.isel(scan=k).load()
    if (labels.values == -1).all():
        if not (ds.motion.isel(scan=k).values >= 0).any():
            raise NotComputed(f"no cell at scan value {float(ds.scan.values[k]):g} is computed yet")
        labels, records = _label_on_the_fly(ds, k)  # a running study: computed, not labelled yet
        partial = 1
    else:
        records, partial = catalogue(ds, k).to_dict("records"), 0
    labels.attrs = {**labels.attrs, **views.flags(views.RESERVED_LABELS)}
    labels.attrs.update({"catalogue_json": json.dumps(views.jsonable(records)), "partial": partial,
                         "fates_json": json.dumps(views.jsonable(fate_sets(ds, k)))})
    return views.named_array(labels, views.axis_names(ds))


def basin_catalogue(labels: xr.DataArray) -> list[dict]:
    """The catalogue records a `basin` result carries."""
    return json.loads(labels.attrs.get("catalogue_json", "[]"))


def _label_on_the_fly(ds: xr.Dataset, k: int) -> tuple[xr.DataArray, list[dict]]:
    from ..attractors import label_cells

    cut = ds.isel(scan=k)[["poincare", "period", "motion", "dsr"]].load()
    nx, ny = cut.sizes["x"], cut.sizes["y"]
    computed = cut.motion.values.ravel() >= 0
    values = np.full(nx * ny, -1, dtype=np.int32)
    records = []
    if computed.any():
        pts = cut.poincare.values.reshape(nx * ny, *cut.poincare.shape[2:])
        lab, cat = label_cells(pts[computed], cut.period.values.ravel()[computed], cut.motion.values.ravel()[computed],
                               cut.dsr.values.ravel()[computed])
        values[computed] = lab
        records = [{"label": a.label, "branch": -1, "motion": a.motion, "period": a.period,
                    "fraction": a.cells / (nx * ny), "dsr": a.dsr, "name": attractor_name(a.motion, a.period)}
                   for a in cat]
    out = xr.DataArray(values.reshape(nx, ny), dims=("x", "y"), coords={"x": cut.x, "y": cut.y, "scan": cut.scan},
                       name="label", attrs=dict(ds.label.attrs))
    return out, records


def sampled_states(store: str | xr.Dataset, value: float, coords: list[str] | None = None,
                   label: int | None = None, branch: int | None = None) -> pd.DataFrame:
    """The initial states of the computed samples at the scan value nearest `value`, with each
    one's label and branch, optionally only those of one attractor (`label`) or branch: where
    in state space its basin lies. `coords` picks state coordinates (default: all 4N), e.g.
    two for a projection. A grid study answers with its cells' initial states (x-major)."""
    ds = open_study(store)
    k = nearest_index(ds.scan.values, value, "value")
    if "initial_state" in ds:
        states = ds.initial_state.values
    else:
        from ..study import Study

        study = Study.from_spec(ds.attrs["spec"])
        _, nx, ny = study.shape
        states = study.initial_states(slice(0, nx), slice(0, ny))
    from pgtcore.vocabulary import state_names  # pgtcore (and Numba) only where a query needs it

    names = state_names(states.shape[1] // 4)
    coords = list(coords) if coords else names
    for c in coords:
        if c not in names:
            raise OutOfGrid("coords", f"{c} is not a state coordinate ({names[0]} .. {names[-1]})")
    labels = ds.label.isel(scan=k).values.reshape(-1)
    if (labels == -1).all():
        raise NotComputed(f"no initial value at scan value {float(ds.scan.values[k]):g} is labelled yet")
    table = branch_of_labels(ds)
    branches = np.where(labels >= 0, branch_at(table, k, labels), labels)
    keep = labels != -1
    if label is not None:
        keep &= labels == label
    if branch is not None:
        keep &= branches == branch
    idx = np.nonzero(keep)[0]
    frame = pd.DataFrame({"sample": idx, "label": labels[idx], "branch": branches[idx]})
    for c in coords:
        frame[c] = states[idx, names.index(c)]
    frame.attrs["scan"] = float(ds.scan.values[k])
    return frame


def lifetime_map(store: str | xr.Dataset, value: float) -> xr.DataArray:
    """How long each initial value wandered at the scan value nearest `value`: the capture
    time of periodic cells, the periods integrated for the others (attrs `captured_json`: per
    row, which cells were captured; the others never escaped within their time)."""
    import pgtcore

    ds = open_study(store)
    k = nearest_index(ds.scan.values, value, "value")
    cut = ds[["transient_periods", "motion"]].isel(scan=k).load()
    motion = cut.motion.values
    if not (motion >= 0).any():
        raise NotComputed(f"no cell at scan value {float(ds.scan.values[k]):g} is computed yet")
    times = cut.transient_periods.where(motion >= 0)
    captured = (motion == pgtcore.Motion.PERIODIC) | (motion == pgtcore.Motion.UNBOUNDED)
    times.attrs = {"long_name": "periods before capture (or integrated, if never captured)", "units": "period",
                   "captured_json": json.dumps(captured.tolist())}
    return views.named_array(times.rename("transient_periods"), views.axis_names(ds))
