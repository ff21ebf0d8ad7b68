"""Post-processing of a study: attractor labels and catalogue per scan value, continuation
of every attractor to the next value, responses, branches, bifurcation events and basin
metrics, written back into the store. Labelling and continuation run per scan chunk (one
task each, chunk-aligned label writes), so they can run on the cluster like the
integration; linking along the scan is a cheap pass over the catalogues."""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from typing import Callable

import numpy as np
import zarr

import pgtcore
from pgtcore.vocabulary import TRANSIENT_LABEL
from pgtcore.survival import cells_escape_rate, escaped_cells, survival_curve

from ..attractors import (NOT_COMPUTED_LABEL, UNBOUNDED_LABEL, UNDETERMINED_LABEL, Attractor, ChaoticSet, Continuation,
                          Event, asymptotic_fractions, basin_entropy, continue_orbit, label_cells, link_scan,
                          match_continuations, resolve_fates, wilson)
from ..study.sampling import fraction_error
from ..store import INDEX_COORDS, StudyStore, zarr_attrs, variable_attrs

# catalogues, continued orbits, chaotic sets (per scan value of the chunk)
ChunkResult = tuple[list[list[Attractor]], list[dict[int, object]], list[list[ChaoticSet]]]


def label_slice(root: zarr.Group, k: int) -> tuple[np.ndarray, list[Attractor], np.ndarray, list[ChaoticSet]]:
    """Labels, catalogue, exit labels and chaotic sets of scan value k from the stored cells:
    the cells past their predictability horizon get their set's fate (attractors.resolve_fates),
    and each attractor counts the cells that keep its label."""
    cut = {name: root[name][k] for name in ("poincare", "period", "motion", "dsr", "final_state", "multiplier_re",
                                            "multiplier_im", "grazing", "lyapunov", "fate", "chaos_box",
                                            "transient_periods", "reason")}
    nx, ny = cut["period"].shape
    flat = {name: v.reshape((nx * ny,) + v.shape[2:]) for name, v in cut.items()}
    times, reason = flat.pop("transient_periods"), flat.pop("reason")
    entry = root["fate_entry"][k].ravel() if "fate_entry" in root else None  # format 6 on
    labels, catalogue = label_computed(flat)
    labels, exits, sets = resolve_fates(labels, flat["fate"], flat["chaos_box"].astype(float), flat["motion"], k,
                                        times=times, entry=entry, reason=reason)
    for a in catalogue:
        a.cells = int((labels == a.label).sum())
    return labels.reshape(nx, ny), catalogue, exits.reshape(nx, ny), sets


def label_computed(flat: dict[str, np.ndarray]) -> tuple[np.ndarray, list[Attractor]]:
    """Labels of the computed cells (motion >= 0); cells not computed keep NOT_COMPUTED_LABEL
    and count in no fraction (a sampled study's capacity beyond the samples it needed). For a
    finished grid every cell is computed and this is label_cells itself."""
    computed = flat["motion"] >= 0
    labels = np.full(computed.shape, NOT_COMPUTED_LABEL, dtype=np.int32)
    if not computed.any():
        return labels, []
    sub = {name: v[computed] for name, v in flat.items()}
    lab, catalogue = label_cells(sub["poincare"], sub["period"], sub["motion"], sub.get("dsr"),
                                 states=sub.get("final_state"),
                                 multipliers=sub["multiplier_re"] + 1j * sub["multiplier_im"]
                                 if "multiplier_re" in sub else None,
                                 grazing=sub.get("grazing"), lyapunov=sub.get("lyapunov"))
    labels[computed] = lab
    return labels, catalogue


def sample_counts(store_url: str, k: int, n: int, storage_options: dict | None = None) -> tuple[list[int], int]:
    """The stopping rule's input at scan index k over the first n samples of a sampled study:
    cells per attractor, then unbounded and undetermined (every fraction the study reports),
    and how many of the n are computed."""
    root = StudyStore(store_url, storage_options).group("r")
    flat = {name: root[name][k, :n, 0] for name in ("poincare", "period", "motion")}
    labels, catalogue = label_computed(flat)
    counts = [a.cells for a in catalogue] + [int((labels == UNBOUNDED_LABEL).sum()),
                                             int((labels == UNDETERMINED_LABEL).sum())]
    return counts, int((labels != NOT_COMPUTED_LABEL).sum())


def label_chunk(store_url: str, scan_chunk: int, storage_options: dict | None = None) -> ChunkResult:
    """Label the chunk's scan values and continue each periodic attractor to the next
    value by Newton (the next value may lie in the following chunk)."""
    store = StudyStore(store_url, storage_options)
    study = store.study()
    root = store.group("r+")
    ss, _, _ = study.block_slices((scan_chunk, 0, 0))
    s = ss.stop - ss.start
    nx, ny = study.shape[1], study.shape[2]
    labels = np.empty((s, nx, ny), dtype=np.int32)
    exits = np.empty((s, nx, ny), dtype=np.int32)
    catalogues, sets = [], []
    for j, k in enumerate(range(ss.start, ss.stop)):
        labels[j], cat, exits[j], found = label_slice(root, k)
        catalogues.append(cat)
        sets.append(found)
    root["label"][ss] = labels
    root["exit_label"][ss] = exits
    settings = study.spec.integration.kernel_settings()
    orbits = []
    for j, k in enumerate(range(ss.start, ss.stop)):
        if k + 1 < study.shape[0] and study.slice_of(k + 1) == study.slice_of(k):  # not across slices of scan2
            nxt = study.params_at(k + 1)
            orbits.append({a.label: continue_orbit(a, nxt, settings) for a in catalogues[j]})
        else:
            orbits.append({})
    return catalogues, orbits, sets


def label_store(store_url: str, client=None, storage_options: dict | None = None,
                on_step: Callable[[str, int, int], None] | None = None) -> None:
    """Label every scan value, continue and link attractors along the scan, store the tables,
    seal. `on_step(phase, done, total)` is told where it stands ("labelling": one step a scan
    chunk, then one for the links and tables; "sealing": one step), and, while a chunk runs
    on the cluster, asked again every fraction of a second (progress only)."""
    step = on_step or (lambda phase, done, total: None)
    store = StudyStore(store_url, storage_options)
    study = store.study()
    store.clear_checksums()  # the labels and tables change now: sealed again at the end
    chunks = range(study.block_grid[0])
    steps = len(chunks) + 1
    step("labelling", 0, steps)
    if client is not None:
        futures = client.map(label_chunk, [store_url] * len(chunks), list(chunks), [storage_options] * len(chunks),
                             pure=False)
        while not all(f.done() for f in futures):  # polled: the phase's progress is told as it goes
            time.sleep(0.2)
            step("labelling", sum(f.done() for f in futures), steps)
        per_chunk = client.gather(futures)
    else:
        per_chunk = []
        for c in chunks:
            per_chunk.append(label_chunk(store_url, c, storage_options))
            step("labelling", len(per_chunk), steps)
    step("labelling", len(chunks), steps)
    catalogues = [cat for cats, _, _ in per_chunk for cat in cats]
    orbits = [orb for _, orbs, _ in per_chunk for orb in orbs]
    sets = [found for _, _, per_value in per_chunk for found in per_value]
    root = store.group("r+")
    labels = [root["label"][k].ravel() for k in range(study.shape[0])]
    events, continuations = link_slices(study, catalogues, labels, orbits)
    _write_tables(root, study, catalogues, labels, events, continuations, store.sampling_state())
    _write_fate_tables(root, study, catalogues, labels, sets)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=UserWarning)
        zarr.consolidate_metadata(store._mapper())
    step("labelling", steps, steps)
    step("sealing", 0, 1)
    store.record_checksums()
    step("sealing", 1, 1)


def link_slices(study, catalogues: list[list[Attractor]], labels: list[np.ndarray], orbits: list[dict[int, object]]
                ) -> tuple[list[Event], list[dict[int, Continuation]]]:
    """Continue and link the attractors along the first scan within every slice of fixed
    scan2 (`Study.slices`; a one-axis study is one slice), each exactly as a one-axis study
    of that slice: nothing is linked across slices. Response and branch ids are numbered on
    across slices (unique in the study), event scan indices are the store's."""
    index = study.poincare_index()
    events: list[Event] = []
    continuations: list[dict[int, Continuation]] = []
    responses = branches = 0
    for points in study.slices():
        cats = catalogues[points.start:points.stop]
        conts = [match_continuations(cats[j], cats[j + 1], orbits[points.start + j], index)
                 for j in range(len(cats) - 1)]
        found = link_scan(cats, labels[points.start:points.stop], conts)
        for a in (a for cat in cats for a in cat):
            a.response, a.branch = a.response + responses, a.branch + branches

        def moved(i: int, by: int) -> int:
            return i + by if i >= 0 else i

        events += [dataclasses.replace(e, scan_index=e.scan_index + points.start,
                                       response_from=moved(e.response_from, responses),
                                       response_to=moved(e.response_to, responses),
                                       branch_from=moved(e.branch_from, branches),
                                       branch_to=moved(e.branch_to, branches)) for e in found]
        continuations += conts + [{}]  # none from a slice's last point to the next slice's first
        ids = [a for cat in cats for a in cat]
        responses = max([responses - 1, *(a.response for a in ids)]) + 1
        branches = max([branches - 1, *(a.branch for a in ids)]) + 1
    return events, continuations[:-1]


def _write_tables(root: zarr.Group, study, catalogues, labels, events, continuations, sampling: dict | None = None
                  ) -> None:
    rows = [(k, a) for k, cat in enumerate(catalogues) for a in cat]
    # fractions are over the computed initial values of each scan value (all cells of a
    # finished grid; the N samples a sampled scan value needed, not the store's capacity)
    computed = np.array([int((lab != NOT_COMPUTED_LABEL).sum()) for lab in labels], dtype=np.int64)
    n_coord = root["poincare"].shape[-1]
    n_points = root["poincare"].shape[-2]
    n_state = root["final_state"].shape[-1]
    n_mult = root["multiplier_re"].shape[-1]
    ends = {(k, lab): c for k, conts in enumerate(continuations) for lab, c in conts.items()}
    table = {
        "attractor_scan": np.array([k for k, _ in rows], dtype=np.int32),
        "attractor_label": np.array([a.label for _, a in rows], dtype=np.int32),
        "attractor_branch": np.array([a.branch for _, a in rows], dtype=np.int32),
        "attractor_response": np.array([a.response for _, a in rows], dtype=np.int32),
        "attractor_motion": np.array([a.motion for _, a in rows], dtype=np.int8),
        "attractor_period": np.array([a.period for _, a in rows], dtype=np.int16),
        "attractor_fraction": np.array([a.cells / max(1, computed[k]) for k, a in rows], dtype=np.float64),
        # binomial standard error sqrt(S (1 - S) / N): exact for random samples, an
        # approximation for grids (docs/campaign.md, "Basin stability")
        "attractor_fraction_err": np.array([fraction_error(a.cells, computed[k]) for k, a in rows],
                                           dtype=np.float64),
        "attractor_dsr": np.array([a.dsr for _, a in rows], dtype=np.float64),
        "attractor_lyapunov": np.array([a.lyapunov for _, a in rows], dtype=np.float64),
        "attractor_spectral_radius": np.array([a.spectral_radius for _, a in rows], dtype=np.float64),
        "attractor_grazing": np.array([a.grazing for _, a in rows], dtype=bool),
        "attractor_continues": np.array([ends[(k, a.label)].successor if (k, a.label) in ends
                                         and ends[(k, a.label)].successor is not None else -1 for k, a in rows],
                                        dtype=np.int32),
    }
    points = np.full((len(rows), n_points, n_coord), np.nan)
    states = np.full((len(rows), n_state), np.nan)
    mult = np.full((len(rows), n_mult), np.nan, dtype=complex)
    for i, (_, a) in enumerate(rows):
        points[i, : len(a.points)] = a.points
        if a.state is not None:
            states[i] = a.state
        mult[i, : a.multipliers.size] = a.multipliers
    s = study.shape[0]
    nx, ny = study.shape[1], study.shape[2]
    entropy, boundary = np.array([basin_entropy(labels[k].reshape(nx, ny)) for k in range(s)]).reshape(s, 2).T
    values = study.scan_values

    def strings(items: list[str]) -> np.ndarray:
        return np.array(items or [""], dtype=str)[: len(items)]

    arrays = {
        **{name: (v, ("attractor",)) for name, v in table.items()},
        "attractor_points": (points, ("attractor", "point", "coord")),
        "attractor_state": (states, ("attractor", "state")),
        "attractor_multiplier_re": (mult.real, ("attractor", "multiplier")),
        "attractor_multiplier_im": (mult.imag, ("attractor", "multiplier")),
        "basin_entropy": (entropy, ("scan",)),
        "boundary_entropy": (boundary, ("scan",)),
        "n_attractors": (np.array([len(c) for c in catalogues], dtype=np.int32), ("scan",)),
        "n_undetermined": (np.array([int((lab == -3).sum()) for lab in labels], dtype=np.int32), ("scan",)),
        "n_unbounded": (np.array([int((lab == -2).sum()) for lab in labels], dtype=np.int32), ("scan",)),
        "n_computed": (computed.astype(np.int64), ("scan",)),
        "event_scan": (np.array([e.scan_index for e in events], dtype=np.int32), ("event",)),
        "event_scan_before": (np.array([values[e.scan_index - 1] for e in events], dtype=np.float64), ("event",)),
        "event_scan_after": (np.array([values[e.scan_index] for e in events], dtype=np.float64), ("event",)),
        "event_kind": (strings([e.kind for e in events]), ("event",)),
        "event_type": (strings([e.type for e in events]), ("event",)),
        "event_detail": (strings([e.detail for e in events]), ("event",)),
        "event_from": (np.array([e.branch_from for e in events], dtype=np.int32), ("event",)),
        "event_to": (np.array([e.branch_to for e in events], dtype=np.int32), ("event",)),
        "event_response_from": (np.array([e.response_from for e in events], dtype=np.int32), ("event",)),
        "event_response_to": (np.array([e.response_to for e in events], dtype=np.int32), ("event",)),
        "event_fraction": (np.array([e.fraction for e in events], dtype=np.float64), ("event",)),
        "event_basin_share": (np.array([e.basin_share for e in events], dtype=np.float64), ("event",)),
    }
    arrays.update(escape_tables(root, study))
    for name, (texts, dims) in study.initial_values.stop_tables(study, sampling).items():
        arrays[name] = (strings(texts), dims)
    for dim, size in (("attractor", len(rows)), ("event", len(events)), ("point", n_points)):
        arrays[dim] = (np.arange(size, dtype=np.int32), (dim,))
    _write_arrays(root, study, arrays)


def _write_arrays(root: zarr.Group, study, arrays: dict[str, tuple[np.ndarray, tuple[str, ...]]]) -> None:
    """The labelling's tables, each one chunk, in the study's names of its axes, with their docs."""
    names = study.spec.dimension_names()  # the store's names of its axes (format 4)
    for name, (values_, dims) in arrays.items():
        shape = values_.shape
        chunks = tuple(max(1, n) for n in shape)
        arr = root.create_array(name, shape=shape, chunks=chunks,
                                dtype=values_.dtype if values_.dtype.kind != "U" else str,
                                dimension_names=tuple(names.get(d, d) for d in dims), overwrite=True)
        if values_.size:
            arr[...] = values_
        for docs in (ESCAPE_DOCS, FATE_DOCS):
            if name in docs:
                arr.attrs.update(docs[name])
        if name in INDEX_COORDS:
            arr.attrs["long_name"] = INDEX_COORDS[name]
        if name == "attractor_motion":
            arr.attrs.update(zarr_attrs(variable_attrs("motion", "motion class of the attractor")))


ESCAPE_DOCS = {
    "escape_rate": {"description": "escape rate kappa of the cells from the chaotic set (capture by a periodic orbit "
                    "or divergence), maximum likelihood over the cell-periods after probe_start", "units": "1/period"},
    "escape_rate_err": {"description": "standard error of escape_rate", "units": "1/period"},
    "escape_rate_bound": {"description": "95 % upper bound of the escape rate when no cell escaped after probe_start",
                          "units": "1/period"},
    "escapes": {"description": "cells captured or diverged after probe_start"},
    "escape_exposure": {"description": "cell-periods at risk after probe_start", "units": "period"},
    "escape_at_risk": {"description": "cells not captured by probe_start"},
    "n_transient": {"description": "cells still chaotic at the budget while their set still escaped "
                    "(undetermined, reason transient)"},
    "survival": {"description": "Kaplan-Meier share of the scan value's cells not yet captured by a periodic orbit "
                 "(nor diverged) at survival_time"},
    "survival_time": {"description": "time of the survival curve", "units": "period"},
}
SURVIVAL_POINTS = 65  # times the stored survival curve is given at, 0 .. the budget


def escape_tables(root: zarr.Group, study) -> dict[str, tuple[np.ndarray, tuple[str, ...]]]:
    """Per scan value: the escape rate of its cells from the chaotic set (capture by a
    periodic orbit or divergence; pgtcore.survival) counted from probe_start on, with its
    standard error or, without an escape, a 95 % bound; how many cells stayed chaotic
    transients (Reason.TRANSIENT); and the Kaplan-Meier survival curve from t = 0."""
    integ = study.spec.integration
    budget = integ.transient_budget
    start = float(min(integ.probe_start, budget))
    times_grid = np.linspace(0.0, float(budget), SURVIVAL_POINTS)
    s = study.shape[0]
    kappa, err, bound, exposure = (np.full(s, np.nan) for _ in range(4))
    escapes, at_risk, transient = (np.zeros(s, dtype=np.int64) for _ in range(3))
    survival = np.full((s, SURVIVAL_POINTS), np.nan)
    for k in range(s):
        motion = root["motion"][k].ravel()
        times = root["transient_periods"][k].ravel().astype(float)
        computed = motion >= 0
        if not computed.any():
            continue
        rate = cells_escape_rate(motion, times, start)
        kappa[k], err[k], bound[k], exposure[k] = rate.kappa, rate.err, rate.bound, rate.exposure
        escapes[k], at_risk[k] = rate.escapes, rate.at_risk
        transient[k] = int((root["reason"][k].ravel() == pgtcore.Reason.TRANSIENT).sum())
        survival[k] = survival_curve(times[computed], escaped_cells(motion[computed]), times_grid)
    return {
        "escape_rate": (kappa, ("scan",)),
        "escape_rate_err": (err, ("scan",)),
        "escape_rate_bound": (bound, ("scan",)),
        "escapes": (escapes, ("scan",)),
        "escape_exposure": (exposure, ("scan",)),
        "escape_at_risk": (at_risk, ("scan",)),
        "n_transient": (transient, ("scan",)),
        "survival": (survival, ("scan", "survival_time")),
        "survival_time": (times_grid, ("survival_time",)),
    }


FATE_DOCS = {
    "attractor_fraction_asymptotic": {"description": "basin fraction as t -> infinity: the attractor's predictable "
                                      "cells plus the cells of every transient chaotic set times the set's exit "
                                      "share to it (docs/model.md, fates)"},
    "attractor_fraction_asymptotic_err": {"description": "standard error of attractor_fraction_asymptotic: the "
                                          "initial values' binomial error and the exit shares' sampling error"},
    "n_past_horizon": {"description": "cells past their predictability horizon on a transient chaotic set "
                       "(label -4): their fate is their set's exit distribution"},
    "n_followed": {"description": "cells followed on past their horizon as their sets' samples"},
    "unbounded_fraction_asymptotic": {"description": "share of the cells that diverge, as t -> infinity"},
    "unbounded_fraction_asymptotic_err": {"description": "its standard error"},
    "undetermined_fraction_asymptotic": {"description": "share of the cells whose fate is not known as t -> "
                                         "infinity: undetermined cells and transient sets whose followed cells "
                                         "never escaped"},
    "undetermined_fraction_asymptotic_err": {"description": "its standard error"},
    "fate_set_scan": {"description": "scan index of the chaotic set"},
    "fate_set_cells": {"description": "past-horizon cells on the set (followed and stopped)"},
    "fate_set_followed": {"description": "cells of the set followed on to their escape or the budget"},
    "fate_set_escapes": {"description": "followed cells that escaped (the exit shares' sample size)"},
    "fate_set_censored": {"description": "followed cells still on the set at the budget"},
    "fate_set_attractor": {"description": "label of the chaotic attractor the set is (its followed cells all stood "
                           "on it), -1 for a transient set"},
    "fate_set_box": {"description": "the set's box [x_min, x_max, v_min, v_max] in the section (x_s1, v_s1)"},
    "fate_set_escape_rate": {"description": "escape rate kappa of the set from its followed cells, each at risk from "
                             "its fate_entry to its capture or the budget (NaN: no followed cell; 0: none escaped)",
                             "units": "1/period"},
    "fate_set_escape_rate_err": {"description": "standard error of fate_set_escape_rate", "units": "1/period"},
    "fate_set_escape_rate_bound": {"description": "95 % upper bound of the escape rate when no followed cell escaped",
                                   "units": "1/period"},
    "fate_set_exposure": {"description": "cell-periods its followed cells were at risk of escape", "units": "period"},
    "fate_exit_set": {"description": "row of the chaotic set (fate_set) the exit is of"},
    "fate_exit_scan": {"description": "scan index of the exit's set"},
    "fate_exit_label": {"description": "where the escapes lead: attractor label at the scan value, -2 unbounded"},
    "fate_exit_count": {"description": "followed cells of the set that escaped there"},
    "fate_exit_share": {"description": "exit share: fate_exit_count / fate_set_escapes"},
    "fate_exit_share_low": {"description": "95 % Wilson interval of the exit share, lower end"},
    "fate_exit_share_high": {"description": "95 % Wilson interval of the exit share, upper end"},
}


def _write_fate_tables(root: zarr.Group, study, catalogues: list[list[Attractor]], labels: list[np.ndarray],
                       sets: list[list[ChaoticSet]]) -> None:
    """The chaotic sets, their exit distributions and the basin fractions as t -> infinity."""
    s = study.shape[0]
    asym, asym_err = [], []
    reserved = {UNBOUNDED_LABEL: (np.full(s, np.nan), np.full(s, np.nan)),
                UNDETERMINED_LABEL: (np.full(s, np.nan), np.full(s, np.nan))}
    for k in range(s):
        targets = [a.label for a in catalogues[k]] + list(reserved)
        f, err = asymptotic_fractions(labels[k], sets[k], targets)
        asym += list(f[: len(catalogues[k])])
        asym_err += list(err[: len(catalogues[k])])
        for i, label in enumerate(reserved):
            reserved[label][0][k], reserved[label][1][k] = f[len(catalogues[k]) + i], err[len(catalogues[k]) + i]
    rows = [c for per in sets for c in per]
    exits = [(i, c, label, count) for i, c in enumerate(rows) for label, count in sorted(c.exits.items())]
    bounds = np.array([wilson(count, c.escapes) for _, c, _, count in exits]).reshape(-1, 2)
    arrays = {
        "attractor_fraction_asymptotic": (np.array(asym, dtype=np.float64), ("attractor",)),
        "attractor_fraction_asymptotic_err": (np.array(asym_err, dtype=np.float64), ("attractor",)),
        "n_past_horizon": (np.array([int((lab == TRANSIENT_LABEL).sum()) for lab in labels], dtype=np.int32),
                           ("scan",)),
        "n_followed": (np.array([sum(c.followed for c in per) for per in sets], dtype=np.int32), ("scan",)),
        "unbounded_fraction_asymptotic": (reserved[UNBOUNDED_LABEL][0], ("scan",)),
        "unbounded_fraction_asymptotic_err": (reserved[UNBOUNDED_LABEL][1], ("scan",)),
        "undetermined_fraction_asymptotic": (reserved[UNDETERMINED_LABEL][0], ("scan",)),
        "undetermined_fraction_asymptotic_err": (reserved[UNDETERMINED_LABEL][1], ("scan",)),
        "fate_set_scan": (np.array([c.scan for c in rows], dtype=np.int32), ("fate_set",)),
        "fate_set_cells": (np.array([c.cells for c in rows], dtype=np.int32), ("fate_set",)),
        "fate_set_followed": (np.array([c.followed for c in rows], dtype=np.int32), ("fate_set",)),
        "fate_set_escapes": (np.array([c.escapes for c in rows], dtype=np.int32), ("fate_set",)),
        "fate_set_censored": (np.array([c.censored for c in rows], dtype=np.int32), ("fate_set",)),
        "fate_set_attractor": (np.array([-1 if c.attractor is None else c.attractor for c in rows], dtype=np.int32),
                               ("fate_set",)),
        "fate_set_box": (np.array([c.box for c in rows], dtype=np.float64).reshape(-1, 4), ("fate_set", "box")),
        **{f"fate_set_{name}": (np.array([math.nan if c.escape is None else getattr(c.escape, attr) for c in rows],
                                         dtype=np.float64), ("fate_set",))
           for name, attr in (("escape_rate", "kappa"), ("escape_rate_err", "err"),
                              ("escape_rate_bound", "bound"), ("exposure", "exposure"))},
        "fate_exit_set": (np.array([i for i, _, _, _ in exits], dtype=np.int32), ("fate_exit",)),
        "fate_exit_scan": (np.array([c.scan for _, c, _, _ in exits], dtype=np.int32), ("fate_exit",)),
        "fate_exit_label": (np.array([label for _, _, label, _ in exits], dtype=np.int32), ("fate_exit",)),
        "fate_exit_count": (np.array([count for _, _, _, count in exits], dtype=np.int32), ("fate_exit",)),
        "fate_exit_share": (np.array([count / c.escapes for _, c, _, count in exits], dtype=np.float64),
                            ("fate_exit",)),
        "fate_exit_share_low": (bounds[:, 0].astype(np.float64), ("fate_exit",)),
        "fate_exit_share_high": (bounds[:, 1].astype(np.float64), ("fate_exit",)),
        "fate_set": (np.arange(len(rows), dtype=np.int32), ("fate_set",)),
        "fate_exit": (np.arange(len(exits), dtype=np.int32), ("fate_exit",)),
    }
    _write_arrays(root, study, arrays)
