"""The dynamic stability and instability rates (DSR, DIR, BDIR) along the scan."""

from __future__ import annotations

import numpy as np
import xarray as xr

from api import views

from .common import branch_at, branch_of_labels, open_study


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
                b = int(branch_at(table, k, lab))
                if b >= 0:
                    row = values[k][labels[k] == lab]
                    curves.setdefault(b, np.full(s, np.nan))[k] = np.nanmean(row) if np.isfinite(row).any() else np.nan
        out["branches"][name] = dict(sorted(curves.items()))
    return out
