"""Where the cells past their predictability horizon go: the chaotic sets and their exit
distributions, basin fractions at a finite time, the escape rates and survival curves."""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

from api import views
from pgtcore.errors import FieldError

from .common import NotComputed, open_study


def fate_sets(store: str | xr.Dataset, scan_index: int | None = None) -> list[dict]:
    """The chaotic sets of the cells past their predictability horizon (one scan value, or
    all), each with its cells, followed cells, escapes, the chaotic attractor it is (or -1:
    transient) and its exit distribution: one record per destination with `label`, `name`
    (P1, unbounded, ...), `count`, `share` and its 95 % Wilson interval `low`, `high`."""
    ds = open_study(store)
    if "fate_set_scan" not in ds:
        return []
    names = _attractor_names(ds)
    out = []
    for i in np.flatnonzero(ds.fate_set_scan.values == scan_index if scan_index is not None
                            else np.ones(ds.sizes.get("fate_set", 0), dtype=bool)):
        k = int(ds.fate_set_scan.values[i])
        rows = np.flatnonzero(ds.fate_exit_set.values == i)
        out.append({"set": int(i), "scan_index": k, "scan": float(ds.scan.values[k]),
                    "cells": int(ds.fate_set_cells.values[i]), "followed": int(ds.fate_set_followed.values[i]),
                    "escapes": int(ds.fate_set_escapes.values[i]), "censored": int(ds.fate_set_censored.values[i]),
                    "attractor": int(ds.fate_set_attractor.values[i]),
                    **{key: float(ds[f"fate_set_{key}"].values[i]) if f"fate_set_{key}" in ds else None
                       for key in ("escape_rate", "escape_rate_err", "escape_rate_bound", "exposure")},
                    "exits": [{"label": int(ds.fate_exit_label.values[r]),
                               "name": names.get((k, int(ds.fate_exit_label.values[r])),
                                                 views.RESERVED_LABELS.get(int(ds.fate_exit_label.values[r]), "?")),
                               "count": int(ds.fate_exit_count.values[r]), "share": float(ds.fate_exit_share.values[r]),
                               "low": float(ds.fate_exit_share_low.values[r]),
                               "high": float(ds.fate_exit_share_high.values[r])} for r in rows]})
    return out


def fractions_at(store: str | xr.Dataset, periods: float) -> pd.DataFrame:
    """Basin fractions at a finite time of `periods` periods, what a brute force run that
    long would find, with standard errors: the predictable cells on their labels once
    captured, the cells past their predictability horizon on their chaotic set with
    probability exp(-kappa (T - entry)) (the set's escape rate) and else through its exit
    distribution (attractors.fractions_at). One row per scan value and destination (label,
    name), and per scan value the share not yet on an attractor at T (label -4: on a chaotic
    set, or a periodic cell captured only after T). A
    store without fate_entry (format 5) has no escape rate per set: refused."""
    from ..attractors import fractions_at as at_time, resolve_fates

    if not np.isfinite(periods) or periods < 0:
        raise FieldError("at_periods", f"must be a finite number of periods >= 0, got {periods!r}")
    ds = open_study(store)
    if "fate_entry" not in ds or "fate_set_scan" not in ds:
        raise ValueError("this store has no escape rates per chaotic set (they come with the labels of a store "
                         "of format 6 on): recompute the study for fractions at a finite time")
    names = _attractor_names(ds)
    rows = []
    for k in range(ds.sizes["scan"]):
        cut = {v: ds[v].isel(scan=k).values.ravel() for v in ("label", "exit_label", "fate", "motion", "reason",
                                                              "transient_periods", "fate_entry")}
        boxes = ds.chaos_box.isel(scan=k).values.reshape(-1, 4).astype(float)
        # the labels before the fates were resolved: a followed cell's own destination
        before = np.where(cut["exit_label"] != -1, cut["exit_label"], cut["label"])
        labels, _, sets = resolve_fates(before, cut["fate"], boxes, cut["motion"], k,
                                        times=cut["transient_periods"], entry=cut["fate_entry"],
                                        reason=cut["reason"])
        targets = sorted({int(lab) for (scan, lab) in names if scan == k}) + [-2, -3]
        f, err, on_set, on_set_err = at_time(labels, sets, targets, float(periods), cut["transient_periods"],
                                             cut["fate_entry"], cut["motion"])
        value = float(ds.scan.values[k])
        for target, fi, ei in zip(targets + [-4], list(f) + [on_set], list(err) + [on_set_err]):
            name = "not yet on an attractor" if target == -4 else \
                names.get((k, target), views.RESERVED_LABELS.get(target, "?"))
            rows.append({"scan_index": k, "scan": value, "label": target, "name": name, "fraction": fi,
                         "fraction_err": ei})
    return pd.DataFrame(rows, columns=["scan_index", "scan", "label", "name", "fraction", "fraction_err"])


def fate_exits(store: str | xr.Dataset) -> pd.DataFrame:
    """The exit distributions of every chaotic set, one row per (set, destination)."""
    rows = [{"set": s["set"], "scan_index": s["scan_index"], "scan": s["scan"], "set_cells": s["cells"],
             "escapes": s["escapes"], **e} for s in fate_sets(store) for e in s["exits"]]
    return pd.DataFrame(rows, columns=["set", "scan_index", "scan", "set_cells", "escapes", "label", "name", "count",
                                       "share", "low", "high"])


def _attractor_names(ds: xr.Dataset) -> dict[tuple[int, int], str]:
    if "attractor_scan" not in ds:
        return {}
    from pgtcore.vocabulary import attractor_name

    return {(int(k), int(lab)): attractor_name(int(m), int(p)) for k, lab, m, p in
            zip(ds.attractor_scan.values, ds.attractor_label.values, ds.attractor_motion.values,
                ds.attractor_period.values)}


ESCAPE_COLUMNS = ("escape_rate", "escape_rate_err", "escape_rate_bound", "escapes", "escape_exposure",
                  "escape_at_risk", "n_transient")


def escape_rates(store: str | xr.Dataset) -> pd.DataFrame:
    """Per scan value, the escape rate of its cells from the chaotic set, as stored by the
    labelling (worker.run.postprocess.escape_tables): kappa per period with its standard error,
    or without an escape the 95 % bound; the mean lifetime 1 / kappa; the escapes and
    cell-periods it rests on; the cells left chaotic transients (reason transient)."""
    ds = open_study(store)
    if "escape_rate" not in ds:
        return pd.DataFrame()
    name = ds.attrs.get("spec", {}).get("scan", {}).get("name", "scan")
    frame = pd.DataFrame({name: ds.scan.values})
    for column in ESCAPE_COLUMNS:
        frame[column] = ds[column].values
    with np.errstate(divide="ignore"):
        frame["lifetime"] = np.where(frame.escape_rate > 0, 1.0 / frame.escape_rate, np.inf)
    return frame


def survival(store: str | xr.Dataset) -> xr.DataArray:
    """The stored Kaplan-Meier survival curves (scan value x time in periods): the share of
    a scan value's cells not yet captured by a periodic orbit (nor diverged)."""
    ds = open_study(store)
    if "survival" not in ds:
        raise NotComputed("the study is not labelled yet: its survival curves come with the labels")
    da = ds.survival.assign_coords(survival_time=ds.survival_time.values)
    da.attrs = {**da.attrs, "start": float(ds.attrs.get("spec", {}).get("integration", {}).get("probe_start", 256))}
    return views.named_array(da, views.axis_names(ds))
