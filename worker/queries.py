"""Read-side queries on a study store (used by the service; usable from Python).

What they return as xarray objects is in the view of `api.views` (dimensions named after
what they hold: `omega`, `x_s1`, `v_s1`, ...; NetCDF-safe attrs); `open_study` is the raw
store for the readers inside this package and the service (dims `scan`, `x`, `y`)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import xarray as xr

from api import views
from pgtcore.errors import FieldError

from .sampling import fraction_error


class OutOfGrid(FieldError, LookupError):
    """A query value outside the study's grid (the service answers 422 naming `field`)."""

    location = ("query",)


class NotComputed(LookupError):
    """Nothing is computed yet where the query looks (the service answers 409)."""


def open_study(store: str | xr.Dataset) -> xr.Dataset:
    """The store as written (dims scan, x, y), for code that works on any study; a view
    (`dataset`) is taken back to those names."""
    return views.unnamed(store) if isinstance(store, xr.Dataset) else xr.open_zarr(store)


def dataset(store: str | xr.Dataset) -> xr.Dataset:
    """The whole study as a researcher takes it away: the view of `api.views.named` (lazy)."""
    return views.named(open_study(store))


def nearest_index(values: np.ndarray, value: float, field: str) -> int:
    """Index of the grid value nearest `value`; a value beyond half a step outside the grid
    is an error rather than silently the first or last value."""
    values = np.asarray(values, dtype=float)
    span = np.diff(np.sort(values))
    half = 0.5 * float(span.min()) if span.size and span.min() > 0 else 1e-9 * max(1.0, abs(float(values[0])))
    if value < values.min() - half or value > values.max() + half:
        raise OutOfGrid(field, f"{value:g} is outside the grid [{values.min():g}, {values.max():g}]"
                        + (f" ({len(values)} values)" if len(values) > 1 else f" (one value: {values[0]:g})"))
    return int(np.abs(values - value).argmin())


def basin(store: str | xr.Dataset, value: float) -> xr.DataArray:
    """Attractor labels over the initial-value grid at the scan value nearest `value`
    (raises OutOfGrid beyond the scan, NotComputed where no cell of that value is done).

    Dims: the grid's coordinates (e.g. x_s1, v_s1), the scan value as a scalar coordinate
    named after the scanned parameter; attrs `catalogue_json` (the attractors at this
    value, JSON records) and `partial` (1: labelled on the fly, the study is running)."""
    ds = open_study(store)
    k = nearest_index(ds.scan.values, value, "value")
    labels = ds.label.isel(scan=k).load()
    if (labels.values == -1).all():
        if not (ds.motion.isel(scan=k).values >= 0).any():
            raise NotComputed(f"no cell at scan value {float(ds.scan.values[k]):g} is computed yet")
        labels, records = _label_on_the_fly(ds, k)  # a running study: computed, not labelled yet
        partial = 1
    else:
        records, partial = catalogue(ds, k).to_dict("records"), 0
    labels.attrs = {**labels.attrs, **views.flags(views.RESERVED_LABELS)}
    labels.attrs.update({"catalogue_json": json.dumps(views.jsonable(records)), "partial": partial})
    return views.named_array(labels, views.axis_names(ds))


def basin_catalogue(labels: xr.DataArray) -> list[dict]:
    """The catalogue records a `basin` result carries."""
    return json.loads(labels.attrs.get("catalogue_json", "[]"))


def _label_on_the_fly(ds: xr.Dataset, k: int) -> tuple[xr.DataArray, list[dict]]:
    from .attractors import label_cells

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
                    "fraction": a.cells / (nx * ny), "dsr": a.dsr} for a in cat]
    out = xr.DataArray(values.reshape(nx, ny), dims=("x", "y"), coords={"x": cut.x, "y": cut.y, "scan": cut.scan},
                       name="label", attrs=dict(ds.label.attrs))
    return out, records


def catalogue(store: str | xr.Dataset, scan_index: int) -> pd.DataFrame:
    ds = open_study(store)
    if "attractor_scan" not in ds:
        return pd.DataFrame()
    sel = ds.attractor_scan.values == scan_index
    names = ["label", "branch", "response", "motion", "period", "fraction", "fraction_err", "dsr", "lyapunov",
             "spectral_radius", "grazing", "continues"]
    return pd.DataFrame({n: ds[f"attractor_{n}"].values[sel] for n in names if f"attractor_{n}" in ds})


def bifurcation(store: str | xr.Dataset, coord: str = "x_s1", x: float | None = None,
                y: float | None = None) -> xr.DataArray:
    """Poincare points of `coord` along the scan axis, for all initial values or the one
    nearest (x, y) (lazy; dims named as in the view: e.g. omega, x_s1, v_s1, record)."""
    ds = open_study(store)
    pts = ds.poincare.sel(coord=coord)
    if x is not None:
        pts = pts.sel(x=x, method="nearest")
    if y is not None:
        pts = pts.sel(y=y, method="nearest")
    if "record" not in pts.coords:
        pts = pts.assign_coords(record=np.arange(pts.sizes["record"]))
    return views.named_array(pts, views.axis_names(ds))


def sections(store: str | xr.Dataset, section: int | None = None) -> pd.DataFrame:
    """Every stored crossing of Pi_s (section +1, x_s1 = D1) and Pi_b (-1, x_s1 = -D1):
    scan value, cell, period in the record, phase t/T and v_s1 (Figs. 10b/12b)."""
    ds = open_study(store)
    if "sections" not in ds:
        return pd.DataFrame(columns=["scan", "x", "y", "section", "period", "phase", "v_s1"])
    sec = ds.sections.values  # (scan, x, y, section, field)
    idx = np.nonzero(np.isfinite(sec[..., 0]))
    rows = sec[idx]
    frame = pd.DataFrame({"scan": ds.scan.values[idx[0]], "x": ds.x.values[idx[1]], "y": ds.y.values[idx[2]],
                          "section": rows[:, 0].astype(int), "period": rows[:, 1].astype(int), "phase": rows[:, 2],
                          "v_s1": rows[:, 3]})
    return frame if section is None else frame[frame.section == section].reset_index(drop=True)


def dsr_curve(store: str | xr.Dataset) -> xr.DataArray:
    """Mean DSR of every attractor branch along the scan (NaN where the branch is absent)."""
    ds = open_study(store)
    branches = np.unique(ds.attractor_branch.values)
    curve = np.full((len(branches), ds.sizes["scan"]), np.nan)
    index = {b: i for i, b in enumerate(branches)}
    for k, b, d in zip(ds.attractor_scan.values, ds.attractor_branch.values, ds.attractor_dsr.values):
        curve[index[b], k] = d
    out = xr.DataArray(curve, dims=("branch", "scan"), coords={"branch": branches, "scan": ds.scan}, name="dsr",
                       attrs={"long_name": "mean DSR of the branch's cells (mesh s1)"})
    return views.named_array(out, views.axis_names(ds))


EVENT_COLUMNS = ["scan", "scan_before", "scan_after", "kind", "type", "branch_from", "branch_to", "response_from",
                 "response_to", "fraction", "basin_share", "detail"]


def events(store: str | xr.Dataset, include_basin_changes: bool = False) -> pd.DataFrame:
    """Bifurcation events along the scan (complete, incomplete, new); basin changes between
    persisting attractors (no bifurcation) only on request."""
    ds = open_study(store)
    if "event_scan" not in ds:
        return pd.DataFrame(columns=EVENT_COLUMNS)
    k = ds.event_scan.values
    frame = pd.DataFrame({"scan": ds.scan.values[k] if len(k) else []})
    for name, var in (("scan_before", "event_scan_before"), ("scan_after", "event_scan_after"), ("kind", "event_kind"),
                      ("type", "event_type"), ("branch_from", "event_from"), ("branch_to", "event_to"),
                      ("response_from", "event_response_from"), ("response_to", "event_response_to"),
                      ("fraction", "event_fraction"), ("basin_share", "event_basin_share"),
                      ("detail", "event_detail")):
        if var in ds:
            frame[name] = ds[var].values
    if not include_basin_changes and "kind" in frame:
        frame = frame[frame.kind != "basin-change"].reset_index(drop=True)
    return frame


def cell_trajectory(spec: dict, scan: float, x: float, y: float, periods: int = 8) -> dict:
    """Recompute one cell (nearest grid point and scan value) densely for a phase portrait."""
    import pgtcore

    from .study import Study

    study = Study.from_spec(spec)
    k = nearest_index(study.scan_values, scan, "scan")
    xv, yv = study.spec.initial_axes()  # a sampled study: x is the sample index, y is 0
    i = nearest_index(xv, x, "x")
    j = nearest_index(yv, y, "y")
    y0 = study.initial_states(slice(i, i + 1), slice(j, j + 1))
    integ = study.spec.integration
    params = study.params_at(k)
    tr = pgtcore.trajectory(params, y0, n_periods=periods, **integ.kernel_settings())
    n = params.n_planets
    motion = f"period-{tr.period}" if tr.period else pgtcore.Motion(tr.motion).name.lower()
    return {"scan": float(study.scan_values[k]), "x": float(xv[i]),
            "y": float(yv[j]), "t": tr.t, "x_s1": tr.y[:, 0], "v_s1": tr.y[:, n],
            "poincare": {"x_s1": tr.poincare[:, 0], "v_s1": tr.poincare[:, n]}, "period": tr.period,
            "motion": motion, "backlash": params.D1, "scan_name": study.spec.scan.name}


# -- figure data (the service's plots and the page draw from these) ---------------------------
def attractor_points(store: str | xr.Dataset, k: int, x_coord: str, y_coord: str) -> dict[int, np.ndarray]:
    """Poincare points of every attractor at scan index `k` in the plane of two stored
    coordinates (e.g. the basin map's axes x_s1, v_s1): label -> (points, 2)."""
    ds = open_study(store)
    if "attractor_points" not in ds or x_coord not in ds.coord.values or y_coord not in ds.coord.values:
        return {}
    sel = np.nonzero(ds.attractor_scan.values == k)[0]
    if not len(sel):
        return {}
    pts = ds.attractor_points.isel(attractor=sel).sel(coord=[x_coord, y_coord]).values
    return {int(lab): pts[i] for i, lab in enumerate(ds.attractor_label.values[sel])}


def branch_of_labels(ds: xr.Dataset) -> np.ndarray:
    """(scan, label + 3) -> branch lookup: column 0..2 are the reserved labels -3..-1."""
    labels = ds.attractor_label.values if "attractor_label" in ds else np.zeros(0, int)
    top = int(labels.max()) + 1 if len(labels) else 0
    table = np.full((ds.sizes["scan"], top + 3), -4, dtype=np.int32)  # -4: computed, no branch
    table[:, :3] = [-3, -2, -1]
    if len(labels):
        table[ds.attractor_scan.values, labels + 3] = ds.attractor_branch.values
    return table


def coloured_bifurcation(store: str | xr.Dataset, coord: str = "x_s1", per_response: int = 6) -> dict:
    """Poincare points along the scan with each point's branch and motion class: per scan
    value and label at most `per_response` cells (cells on one attractor share its points,
    so this draws every response without loading every cell of a large study)."""
    ds = open_study(store)
    if coord not in ds.coord.values:
        raise OutOfGrid("coord", f"{coord} is not stored (stored: {', '.join(map(str, ds.coord.values))})")
    table = branch_of_labels(ds)
    xs, ys, bs, ms = [], [], [], []
    scan = ds.scan.values
    labels_all = ds.label.values
    motion_all = ds.motion.values
    for k in range(ds.sizes["scan"]):
        lab = labels_all[k].ravel()
        mot = motion_all[k].ravel()
        if not (mot >= 0).any():
            continue
        pick = []
        for v in np.unique(lab[mot >= 0]):
            pick.extend(np.nonzero((lab == v) & (mot >= 0))[0][:per_response].tolist())
        pick = np.array(sorted(pick))
        nx, ny = labels_all.shape[1:]
        pts = ds.poincare.isel(scan=k).sel(coord=coord).values.reshape(nx * ny, -1)[pick]
        branch = np.where(lab[pick] + 3 < table.shape[1], table[k, np.clip(lab[pick] + 3, 0, None)], -4)
        n = pts.shape[1]
        xs.append(np.full(pts.size, scan[k]))
        ys.append(pts.ravel())
        bs.append(np.repeat(branch, n))
        ms.append(np.repeat(mot[pick], n))
    cat = lambda parts, dt: np.concatenate(parts).astype(dt) if parts else np.zeros(0, dt)  # noqa: E731
    x, y, b, m = cat(xs, float), cat(ys, float), cat(bs, int), cat(ms, int)
    ok = np.isfinite(y)
    return {"scan": x[ok], "value": y[ok], "branch": b[ok], "motion": m[ok], "coord": coord}


def fractions(store: str | xr.Dataset) -> dict:
    """Basin fraction of every branch along the scan, and of the reserved labels
    (unbounded -2, not converged -3, not computed -1), from the stored labels."""
    ds = open_study(store)
    s = ds.sizes["scan"]
    table = branch_of_labels(ds)
    labels = ds.label.values.reshape(s, -1)
    sampled = _sampled(ds)
    # a grid's fractions are over all its cells (a running study shows its "not computed"
    # share); a sampled study's over the N samples each scan value computed, not the capacity
    cells = (labels != -1).sum(axis=1) if sampled else np.full(s, labels.shape[1])
    per = np.maximum(cells, 1)
    branches: dict[int, np.ndarray] = {}
    reserved = {r: (labels == r).sum(axis=1) / per for r in ((-2, -3) if sampled else (-2, -3, -1))}
    for k in range(s):
        counts = np.bincount(labels[k][labels[k] >= 0])
        for lab in np.nonzero(counts)[0]:
            b = int(table[k, lab + 3]) if lab + 3 < table.shape[1] else -4
            if b < 0:
                continue
            branches.setdefault(b, np.zeros(s))[k] += counts[lab] / per[k]
    n = np.where(cells > 0, cells, 0)

    def err(f: np.ndarray) -> np.ndarray:
        return fraction_error(f * n, n)

    return {"scan": ds.scan.values, "branches": dict(sorted(branches.items())), "reserved": reserved, "n": n,
            "branches_err": {b: err(f) for b, f in sorted(branches.items())},
            "reserved_err": {r: err(f) for r, f in reserved.items()}}


def _sampled(ds: xr.Dataset) -> bool:
    return "initial_state" in ds or bool((ds.attrs.get("spec") or {}).get("samples"))


def basin_stability(store: str | xr.Dataset) -> pd.DataFrame:
    """Basin stability along the scan: per scan value the fraction of the initial values
    (samples, or grid cells) that reach each attractor, with its standard error
    sqrt(S (1 - S) / N) and N, and the reserved classes (unbounded, undetermined); for a
    sampled study also why it stopped (n, target, budget)."""
    ds = open_study(store)
    columns = ["scan_index", "scan", "label", "branch", "response", "motion", "period", "fraction", "fraction_err", "n"]
    if "attractor_scan" not in ds or "n_computed" not in ds:
        return pd.DataFrame(columns=columns)
    k = ds.attractor_scan.values
    n = ds.n_computed.values
    frame = pd.DataFrame({"scan_index": k, "scan": ds.scan.values[k], "label": ds.attractor_label.values,
                          "branch": ds.attractor_branch.values, "response": ds.attractor_response.values,
                          "motion": ds.attractor_motion.values, "period": ds.attractor_period.values,
                          "fraction": ds.attractor_fraction.values,
                          "fraction_err": ds.attractor_fraction_err.values if "attractor_fraction_err" in ds
                          else fraction_error(ds.attractor_fraction.values * n[k], n[k]), "n": n[k]})
    rows = [frame]
    for label, var, motion in ((-2, "n_unbounded", 4), (-3, "n_undetermined", 0)):
        if var in ds:
            c = ds[var].values
            keep = c > 0
            idx = np.nonzero(keep)[0]
            rows.append(pd.DataFrame({"scan_index": idx, "scan": ds.scan.values[idx], "label": label, "branch": -1,
                                      "response": -1, "motion": motion, "period": 0,
                                      "fraction": c[idx] / np.maximum(n[idx], 1),
                                      "fraction_err": fraction_error(c[idx], n[idx]), "n": n[idx]}))
    out = pd.concat(rows, ignore_index=True).sort_values(["scan_index", "label"], kind="stable").reset_index(drop=True)
    if "sample_stop" in ds:
        out["stop"] = ds.sample_stop.values[out.scan_index.values]
    return out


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
        from .study import Study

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
    branches = np.where(labels >= 0, table[k, np.clip(labels + 3, 0, table.shape[1] - 1)], labels)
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


def rate_curves(store: str | xr.Dataset) -> dict:
    """DSR, DIR and BDIR of mesh s1 per branch along the scan (mean over the branch's
    cells) and their means over all computed initial values."""
    ds = open_study(store)
    s = ds.sizes["scan"]
    table = branch_of_labels(ds)
    labels = ds.label.values.reshape(s, -1)
    out: dict = {"scan": ds.scan.values, "branches": {}, "mean": {}}
    for name in ("dsr", "dir", "bdir"):
        values = ds[name].values.reshape(s, -1)
        out["mean"][name] = np.array([np.nanmean(r) if np.isfinite(r).any() else np.nan for r in values])
        curves: dict[int, np.ndarray] = {}
        for k in range(s):
            for lab in np.unique(labels[k][labels[k] >= 0]):
                b = int(table[k, lab + 3]) if lab + 3 < table.shape[1] else -4
                if b >= 0:
                    row = values[k][labels[k] == lab]
                    curves.setdefault(b, np.full(s, np.nan))[k] = np.nanmean(row) if np.isfinite(row).any() else np.nan
        out["branches"][name] = dict(sorted(curves.items()))
    return out


def branch_nodes(store: str | xr.Dataset) -> list[dict]:
    """The catalogue as nodes of the branch diagram: one per response and scan value."""
    ds = open_study(store)
    if "attractor_scan" not in ds:
        return []
    k = ds.attractor_scan.values
    frame = pd.DataFrame({"scan": ds.scan.values[k], "branch": ds.attractor_branch.values,
                          "response": ds.attractor_response.values, "motion": ds.attractor_motion.values,
                          "period": ds.attractor_period.values, "fraction": ds.attractor_fraction.values})
    if "attractor_fraction_err" in ds:
        frame["fraction_err"] = ds.attractor_fraction_err.values
    return frame.to_dict("records")


def catalogue_table(store: str | xr.Dataset) -> pd.DataFrame:
    """The whole attractor catalogue, one row per attractor and scan value (with the value)."""
    ds = open_study(store)
    if "attractor_scan" not in ds:
        return pd.DataFrame()
    k = ds.attractor_scan.values
    frame = pd.DataFrame({"scan_index": k, ds.attrs.get("spec", {}).get("scan", {}).get("name", "scan"):
                          ds.scan.values[k]})
    for n in ("label", "branch", "response", "motion", "period", "fraction", "fraction_err", "dsr", "lyapunov",
              "spectral_radius", "grazing", "continues"):
        if f"attractor_{n}" in ds:
            frame[n] = ds[f"attractor_{n}"].values
    return frame


# -- take-away files ------------------------------------------------------------------------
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
    """The catalogue (`attractor` dim) or events (`event` dim) of a view as a Dataset."""
    dim = {"catalogue": "attractor", "events": "event"}[table]
    keep = [n for n, v in ds.data_vars.items() if v.dims[:1] == (dim,)]
    return ds[keep]  # with the coordinates of those variables' dims
