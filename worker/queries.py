"""Read-side queries on a study store (used by the service; usable from Python)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr


def open_study(store: str | xr.Dataset) -> xr.Dataset:
    return store if isinstance(store, xr.Dataset) else xr.open_zarr(store)


def basin(store: str | xr.Dataset, value: float) -> xr.DataArray:
    """Attractor labels over the initial-value grid at the scan value nearest `value`."""
    ds = open_study(store)
    k = int(np.abs(ds.scan.values - value).argmin())
    labels = ds.label.isel(scan=k).load()
    if (labels.values == -1).all():
        return _label_on_the_fly(ds, k)  # a running study: its slice may be computed, not labelled yet
    labels.attrs["catalogue"] = catalogue(ds, k).to_dict("records")
    return labels


def _label_on_the_fly(ds: xr.Dataset, k: int) -> xr.DataArray:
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
                       name="label", attrs={"catalogue": records, "partial": True})
    return out


def catalogue(store: str | xr.Dataset, scan_index: int) -> pd.DataFrame:
    ds = open_study(store)
    if "attractor_scan" not in ds:
        return pd.DataFrame()
    sel = ds.attractor_scan.values == scan_index
    names = ["label", "branch", "response", "motion", "period", "fraction", "dsr", "lyapunov", "spectral_radius",
             "grazing", "continues"]
    return pd.DataFrame({n: ds[f"attractor_{n}"].values[sel] for n in names if f"attractor_{n}" in ds})


def bifurcation(store: str | xr.Dataset, coord: str = "x_s1", x: float | None = None,
                y: float | None = None) -> xr.DataArray:
    """Poincare points of `coord` along the scan axis, for all initial values or the one
    nearest (x, y)."""
    ds = open_study(store)
    pts = ds.poincare.sel(coord=coord)
    if x is not None:
        pts = pts.sel(x=x, method="nearest")
    if y is not None:
        pts = pts.sel(y=y, method="nearest")
    return pts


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
    return xr.DataArray(curve, dims=("branch", "scan"), coords={"branch": branches, "scan": ds.scan.values},
                        name="dsr")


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
    k = int(np.abs(study.scan_values - scan).argmin())
    i = int(np.abs(study.spec.grid.x.array() - x).argmin())
    j = int(np.abs(study.spec.grid.y.array() - y).argmin())
    y0 = study.initial_states(slice(i, i + 1), slice(j, j + 1))
    integ = study.spec.integration
    params = study.params_at(k)
    tr = pgtcore.trajectory(params, y0, n_periods=periods, **integ.kernel_settings())
    n = params.n_planets
    motion = f"period-{tr.period}" if tr.period else pgtcore.Motion(tr.motion).name.lower()
    return {"scan": float(study.scan_values[k]), "x": float(study.spec.grid.x.array()[i]),
            "y": float(study.spec.grid.y.array()[j]), "t": tr.t, "x_s1": tr.y[:, 0], "v_s1": tr.y[:, n],
            "poincare": {"x_s1": tr.poincare[:, 0], "v_s1": tr.poincare[:, n]}, "period": tr.period,
            "motion": motion, "backlash": params.D1, "scan_name": study.spec.scan.name}
