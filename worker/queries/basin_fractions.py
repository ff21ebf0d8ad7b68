"""Basin fractions along the scan: per branch and reserved class from the stored labels, as
t -> infinity, and the basin stability table with its standard errors."""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

from ..study.sampling import fraction_error
from .common import TRANSIENT, _study_of, branch_at, branch_of_labels, open_study


def fractions(store: str | xr.Dataset) -> dict:
    """Basin fraction of every branch along the scan, and of the reserved labels
    (unbounded -2, not converged -3, not computed -1), from the stored labels."""
    ds = open_study(store)
    s = ds.sizes["scan"]
    table = branch_of_labels(ds)
    labels = ds.label.values.reshape(s, -1)
    # a grid's fractions are over all its cells (a running study shows its "not computed"
    # share); a sampled study's over the N samples each scan value computed, not the capacity
    cells, counted = _study_of(ds).initial_values.counted(labels)
    per = np.maximum(cells, 1)
    branches: dict[int, np.ndarray] = {}
    counted = tuple(counted) + ((TRANSIENT,) if (labels == TRANSIENT).any() else ())
    reserved = {r: (labels == r).sum(axis=1) / per for r in counted}
    for k in range(s):
        counts = np.bincount(labels[k][labels[k] >= 0])
        for lab in np.nonzero(counts)[0]:
            b = int(branch_at(table, k, lab))
            if b < 0:
                continue
            branches.setdefault(b, np.zeros(s))[k] += counts[lab] / per[k]
    n = np.where(cells > 0, cells, 0)

    def err(f: np.ndarray) -> np.ndarray:
        return fraction_error(f * n, n)

    out = {"scan": ds.scan.values, "branches": dict(sorted(branches.items())), "reserved": reserved, "n": n,
           "branches_err": {b: err(f) for b, f in sorted(branches.items())},
           "reserved_err": {r: err(f) for r, f in reserved.items()}}
    out.update(asymptotic_fractions(ds))
    return out


def asymptotic_fractions(ds: xr.Dataset) -> dict:
    """Basin fractions as t -> infinity per branch and reserved class (unbounded,
    undetermined), with standard errors: each branch's predictable cells plus the cells of
    every transient chaotic set times the set's exit share to it (docs/model.md, fates).
    Empty for a study not labelled yet."""
    if "attractor_fraction_asymptotic" not in ds:
        return {}
    s = ds.sizes["scan"]
    branches: dict[int, np.ndarray] = {}
    variance: dict[int, np.ndarray] = {}
    for k, b, f, e in zip(ds.attractor_scan.values, ds.attractor_branch.values,
                          ds.attractor_fraction_asymptotic.values, ds.attractor_fraction_asymptotic_err.values):
        if b < 0 or not np.isfinite(f):
            continue
        branches.setdefault(int(b), np.zeros(s))[k] += f
        variance.setdefault(int(b), np.zeros(s))[k] += e * e  # attractors of one branch at one value: rare
    reserved = {-2: ds.unbounded_fraction_asymptotic.values, -3: ds.undetermined_fraction_asymptotic.values}
    reserved_err = {-2: ds.unbounded_fraction_asymptotic_err.values, -3: ds.undetermined_fraction_asymptotic_err.values}
    return {"branches_asymptotic": dict(sorted(branches.items())),
            "branches_asymptotic_err": {b: np.sqrt(v) for b, v in sorted(variance.items())},
            "reserved_asymptotic": reserved, "reserved_asymptotic_err": reserved_err}


def basin_stability(store: str | xr.Dataset) -> pd.DataFrame:
    """Basin stability along the scan: per scan value the fraction of the initial values
    (samples, or grid cells) that reach each attractor, with its standard error
    sqrt(S (1 - S) / N) and N, and the reserved classes (unbounded, undetermined); for a
    sampled study also why it stopped (n, target, budget)."""
    ds = open_study(store)
    columns = ["scan_index", "scan", "label", "branch", "response", "motion", "period", "fraction", "fraction_err", "n",
               "fraction_asymptotic", "fraction_asymptotic_err"]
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
    asymptotic = "attractor_fraction_asymptotic" in ds
    if asymptotic:
        frame["fraction_asymptotic"] = ds.attractor_fraction_asymptotic.values
        frame["fraction_asymptotic_err"] = ds.attractor_fraction_asymptotic_err.values
    rows = [frame]
    for label, var, motion, after in ((-2, "n_unbounded", 4, "unbounded_fraction_asymptotic"),
                                      (-3, "n_undetermined", 0, "undetermined_fraction_asymptotic"),
                                      (TRANSIENT, "n_past_horizon", 0, None)):
        if var in ds:
            c = ds[var].values
            later = ds[after].values if after and after in ds else np.zeros(len(c))
            keep = (c > 0) | (np.nan_to_num(later) > 0)
            idx = np.nonzero(keep)[0]
            part = pd.DataFrame({"scan_index": idx, "scan": ds.scan.values[idx], "label": label, "branch": -1,
                                 "response": -1, "motion": motion, "period": 0,
                                 "fraction": c[idx] / np.maximum(n[idx], 1),
                                 "fraction_err": fraction_error(c[idx], n[idx]), "n": n[idx]})
            if asymptotic:  # a transient's cells all leave it: none is on it as t -> infinity
                part["fraction_asymptotic"] = later[idx]
                part["fraction_asymptotic_err"] = ds[f"{after}_err"].values[idx] if after else 0.0
            rows.append(part)
    out = pd.concat(rows, ignore_index=True).sort_values(["scan_index", "label"], kind="stable").reset_index(drop=True)
    if "sample_stop" in ds:
        out["stop"] = ds.sample_stop.values[out.scan_index.values]
    return out
