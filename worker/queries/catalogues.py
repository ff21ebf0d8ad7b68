"""The attractor catalogue and what links it along the scan: its rows at one scan value or
whole (with the transient chaotic sets), the branch diagram's nodes, the bifurcation events."""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

from api import views

from pgtcore.vocabulary import LABEL_NAMES, TRANSIENT_LABEL, attractor_name

from .common import TRANSIENT, open_study

SADDLE = LABEL_NAMES[TRANSIENT_LABEL]  # the `kind` of a catalogue_table row of a transient chaotic set


def scan_values(ds: xr.Dataset, k: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """The first scan parameter's values at scan indices `k`, and a two-parameter map's
    second one's (None for a one-axis study): a map's tables are addressed by both values,
    never by the flattened index."""
    layout = views.scan_axes(ds)
    if layout is None:
        return ds.scan.values[k], None
    first, second = layout["axes"]
    return ds[first].values[k], ds[second].values[k]


def catalogue(store: str | xr.Dataset, scan_index: int) -> pd.DataFrame:
    """The attractors at one scan index, one row each, with `name` (the vocabulary's: P3,
    chaotic, quasi-periodic) for whoever shows them."""
    ds = open_study(store)
    if "attractor_scan" not in ds:
        return pd.DataFrame()
    sel = ds.attractor_scan.values == scan_index
    names = ["label", "branch", "response", "motion", "period", "fraction", "fraction_err", "fraction_asymptotic",
             "fraction_asymptotic_err", "dsr", "lyapunov", "spectral_radius", "grazing", "continues"]
    frame = pd.DataFrame({n: ds[f"attractor_{n}"].values[sel] for n in names if f"attractor_{n}" in ds})
    frame["name"] = [attractor_name(int(m), int(p)) for m, p in zip(frame["motion"], frame["period"])]
    return frame


EVENT_COLUMNS = ["scan", "scan_before", "scan_after", "kind", "type", "branch_from", "branch_to", "response_from",
                 "response_to", "fraction", "basin_share", "detail"]


def events(store: str | xr.Dataset, include_basin_changes: bool = False) -> pd.DataFrame:
    """Bifurcation events along the scan (complete, incomplete, new); basin changes between
    persisting attractors (no bifurcation) only on request."""
    ds = open_study(store)
    if "event_scan" not in ds:
        return pd.DataFrame(columns=EVENT_COLUMNS)
    k = ds.event_scan.values
    first, second = scan_values(ds, k)
    frame = pd.DataFrame({"scan": first})
    if second is not None:  # a map: the slice's scan2 value
        frame["scan2"] = second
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


def branch_nodes(store: str | xr.Dataset) -> list[dict]:
    """The catalogue as nodes of the branch diagram: one per response and scan value."""
    ds = open_study(store)
    if "attractor_scan" not in ds:
        return []
    k = ds.attractor_scan.values
    first, second = scan_values(ds, k)
    frame = pd.DataFrame({"scan": first, "branch": ds.attractor_branch.values,
                          "response": ds.attractor_response.values, "motion": ds.attractor_motion.values,
                          "period": ds.attractor_period.values, "fraction": ds.attractor_fraction.values})
    if "attractor_fraction_err" in ds:
        frame["fraction_err"] = ds.attractor_fraction_err.values
    if second is not None:
        frame["scan2"] = second
    return frame.to_dict("records")


def catalogue_table(store: str | xr.Dataset) -> pd.DataFrame:
    """The whole attractor catalogue, one row per attractor and scan value (with the value),
    `kind` "attractor"; then one row per scan value whose cells escaped from chaos after
    probe_start, `kind` SADDLE, "transient chaotic set" (a chaotic saddle found on the way: no
    attractor, no label), with its escape rate and the share of cells it still held at the
    budget (`fraction`: the cells left TRANSIENT). A row names its point by its values (a
    map's two): the store's scan index orders the rows and is no column."""
    ds = open_study(store)
    if "attractor_scan" not in ds:
        return pd.DataFrame()
    return _by_values(_catalogue_rows(ds))


def _by_values(frame: pd.DataFrame) -> pd.DataFrame:
    """The rows in the store's scan order, without its index: a map's flattened scan_point is
    no parameter (the values name the point)."""
    return frame.sort_values(["scan_index", "kind"], kind="stable").drop(columns="scan_index") \
        .reset_index(drop=True)


def _catalogue_rows(ds: xr.Dataset) -> pd.DataFrame:
    k = ds.attractor_scan.values
    spec = ds.attrs.get("spec", {})
    name = spec.get("scan", {}).get("name", "scan")
    name2 = (spec.get("scan2") or {}).get("name")

    def both(k: np.ndarray) -> dict:
        first, second = scan_values(ds, k)
        return {name: first} if second is None else {name: first, name2: second}

    frame = pd.DataFrame({"scan_index": k, **both(k)})
    frame["kind"] = "attractor"
    for n in ("label", "branch", "response", "motion", "period", "fraction", "fraction_err", "dsr", "lyapunov",
              "spectral_radius", "grazing", "continues"):
        if f"attractor_{n}" in ds:
            frame[n] = ds[f"attractor_{n}"].values
    if "escapes" not in ds:
        return frame
    import pgtcore

    leaking = np.flatnonzero(ds.escapes.values > 0)
    if "fate_set_scan" in ds:  # one row per transient chaotic set past the horizon, its cells' share (label -4)
        transient = np.flatnonzero(ds.fate_set_attractor.values < 0)
        at = ds.fate_set_scan.values[transient]
        seen_only = np.setdiff1d(leaking, at)  # cells escaped, none stayed past its horizon
        k = np.concatenate([at, seen_only]).astype(int)
        saddles = pd.DataFrame({"scan_index": k, **both(k), "kind": SADDLE,
                                "label": TRANSIENT, "branch": -1, "response": -1,
                                "motion": int(pgtcore.Motion.CHAOTIC), "period": 0,
                                "fraction": np.concatenate([ds.fate_set_cells.values[transient], np.zeros(len(seen_only))])
                                / np.maximum(ds.n_computed.values[k], 1),
                                "escape_rate": ds.escape_rate.values[k], "escape_rate_err": ds.escape_rate_err.values[k],
                                "set": np.concatenate([transient, np.full(len(seen_only), -1)]),
                                "escapes": np.concatenate([ds.fate_set_escapes.values[transient],
                                                           np.zeros(len(seen_only), dtype=int)])})
        return pd.concat([frame, saddles], ignore_index=True)
    computed = np.maximum(ds.n_computed.values[leaking], 1)
    saddles = pd.DataFrame({"scan_index": leaking, **both(leaking), "kind": SADDLE,
                            "label": -3, "branch": -1, "response": -1, "motion": int(pgtcore.Motion.CHAOTIC),
                            "period": 0, "fraction": ds.n_transient.values[leaking] / computed,
                            "escape_rate": ds.escape_rate.values[leaking],
                            "escape_rate_err": ds.escape_rate_err.values[leaking]})
    return pd.concat([frame, saddles], ignore_index=True)
