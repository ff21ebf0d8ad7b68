"""Poincare points along the scan: the bifurcation diagram of the cells and of the
catalogued attractors, the section crossings, the attractors' points in a plane (the data the
service's figures draw)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

from api import views

from .common import OutOfGrid, branch_at, branch_of_labels, open_study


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


def attractor_diagram(store: str | xr.Dataset, coord: str = "x_s1") -> list[dict]:
    """Every catalogued attractor at every scan value with its Poincare points of `coord`
    (one row each: scan, label, branch, response, motion, period, fraction, points): what
    the bifurcation figure draws, each attractor once whatever its basin share."""
    ds = open_study(store)
    if coord not in ds.coord.values:
        raise OutOfGrid("coord", f"{coord} is not stored (stored: {', '.join(map(str, ds.coord.values))})")
    if "attractor_scan" not in ds:
        return []
    k = ds.attractor_scan.values
    points = ds.attractor_points.sel(coord=coord).values
    scan = ds.scan.values
    rows = []
    for i in range(len(k)):
        rows.append({"scan": float(scan[k[i]]), "label": int(ds.attractor_label.values[i]),
                     "branch": int(ds.attractor_branch.values[i]), "response": int(ds.attractor_response.values[i]),
                     "motion": int(ds.attractor_motion.values[i]), "period": int(ds.attractor_period.values[i]),
                     "fraction": float(ds.attractor_fraction.values[i]), "points": points[i]})
    return rows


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
        branch = branch_at(table, k, lab[pick])
        n = pts.shape[1]
        xs.append(np.full(pts.size, scan[k]))
        ys.append(pts.ravel())
        bs.append(np.repeat(branch, n))
        ms.append(np.repeat(mot[pick], n))
    cat = lambda parts, dt: np.concatenate(parts).astype(dt) if parts else np.zeros(0, dt)  # noqa: E731
    x, y, b, m = cat(xs, float), cat(ys, float), cat(bs, int), cat(ms, int)
    ok = np.isfinite(y)
    return {"scan": x[ok], "value": y[ok], "branch": b[ok], "motion": m[ok], "coord": coord}
