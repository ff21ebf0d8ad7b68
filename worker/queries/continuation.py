"""The results of a study's orbit continuation (the group `orbit_continuation`)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from .common import NotComputed


def orbit_continuation(store: str) -> xr.Dataset:
    """The study's continued branches, bifurcations and two-parameter curves (the group
    `orbit_continuation`); bifurcation kinds as names, evidence per bifurcation (JSON).
    A continuation that found no branch is a result: every array with size 0 and attrs
    `status` (no-branch or failed), `reason`, `failures` and `tried` saying why; NotComputed
    only while the group is not written whole."""
    try:
        ds = xr.open_zarr(store, group="orbit_continuation", consolidated=False)
    except (KeyError, FileNotFoundError, OSError, ValueError):
        raise NotComputed("this study has no orbit continuation (yet)") from None
    if not ds.attrs.get("complete"):
        # a group left half-written by an interrupted or failed run (before this version, a
        # continuation with no branch): not a result to read
        raise NotComputed("this study's orbit continuation is not complete (not run yet, interrupted, or written "
                          "by a run that failed)")
    ds = ds.load()
    ds.attrs.setdefault("status", "ok" if ds.sizes.get("branch", 0) else "no-branch")
    ds.attrs.setdefault("reason", "")
    kinds = list(ds.attrs.get("kinds", []))
    codes = ds["bifurcation_kind"].values if "bifurcation_kind" in ds else np.zeros(0, np.int8)
    ds["bifurcation_type"] = ("bifurcation", np.array([kinds[k] for k in codes], dtype=object))
    curve_kinds = list(ds.attrs.get("curve_kinds", []))
    codes = ds["curve_kind"].values if "curve_kind" in ds else np.zeros(0, np.int8)
    ds["curve_type"] = ("curve", np.array([curve_kinds[k] for k in codes], dtype=object))
    return ds
