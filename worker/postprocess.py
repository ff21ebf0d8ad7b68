"""Post-processing of a finished study: attractor labels, catalogue, branches, events and
basin metrics, written back into the store. Per scan chunk (one task each, chunk-aligned
label writes), so it can run on the cluster like the integration."""

from __future__ import annotations

import warnings

import numpy as np
import zarr

from .attractors import Attractor, basin_entropy, label_cells, link_branches
from .store import StudyStore


def label_chunk(store_url: str, scan_chunk: int, storage_options: dict | None = None) -> list[list[Attractor]]:
    store = StudyStore(store_url, storage_options)
    study = store.study()
    root = store.group("r+")
    ss, _, _ = study.block_slices((scan_chunk, 0, 0))
    poincare = root["poincare"][ss]
    period = root["period"][ss]
    motion = root["motion"][ss]
    dsr = root["dsr"][ss]
    s, nx, ny = period.shape
    labels = np.empty((s, nx, ny), dtype=np.int32)
    catalogues = []
    for k in range(s):
        lab, cat = label_cells(poincare[k].reshape(nx * ny, *poincare.shape[3:]), period[k].ravel(),
                               motion[k].ravel(), dsr[k].ravel())
        labels[k] = lab.reshape(nx, ny)
        catalogues.append(cat)
    root["label"][ss] = labels
    return catalogues


def label_store(store_url: str, client=None, storage_options: dict | None = None) -> None:
    """Label every scan value, link branches along the scan and store the tables."""
    store = StudyStore(store_url, storage_options)
    study = store.study()
    chunks = range(study.block_grid[0])
    if client is not None:
        futures = client.map(label_chunk, [store_url] * len(chunks), list(chunks), [storage_options] * len(chunks),
                             pure=False)
        per_chunk = client.gather(futures)
    else:
        per_chunk = [label_chunk(store_url, c, storage_options) for c in chunks]
    catalogues = [cat for chunk in per_chunk for cat in chunk]
    root = store.group("r+")
    labels = [root["label"][k].ravel() for k in range(study.shape[0])]
    events = link_branches(catalogues, labels)
    _write_tables(root, study, catalogues, labels, events)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=UserWarning)
        zarr.consolidate_metadata(store._mapper())


def _write_tables(root: zarr.Group, study, catalogues, labels, events) -> None:
    rows = [(k, a) for k, cat in enumerate(catalogues) for a in cat]
    n_coord = root["poincare"].shape[-1]
    n_points = root["poincare"].shape[-2]
    cells = labels[0].size if labels else 0
    table = {
        "attractor_scan": np.array([k for k, _ in rows], dtype=np.int32),
        "attractor_label": np.array([a.label for _, a in rows], dtype=np.int32),
        "attractor_branch": np.array([a.branch for _, a in rows], dtype=np.int32),
        "attractor_motion": np.array([a.motion for _, a in rows], dtype=np.int8),
        "attractor_period": np.array([a.period for _, a in rows], dtype=np.int16),
        "attractor_fraction": np.array([a.cells / cells for _, a in rows], dtype=np.float64),
        "attractor_dsr": np.array([a.dsr for _, a in rows], dtype=np.float64),
    }
    points = np.full((len(rows), n_points, n_coord), np.nan)
    for i, (_, a) in enumerate(rows):
        points[i, : len(a.points)] = a.points
    s = study.shape[0]
    nx, ny = study.shape[1], study.shape[2]
    entropy, boundary = np.array([basin_entropy(labels[k].reshape(nx, ny)) for k in range(s)]).reshape(s, 2).T
    kinds = np.array([e.kind for e in events] or [""], dtype=str)[: len(events)]
    arrays = {
        **{name: (v, ("attractor",)) for name, v in table.items()},
        "attractor_points": (points, ("attractor", "point", "coord")),
        "basin_entropy": (entropy, ("scan",)),
        "boundary_entropy": (boundary, ("scan",)),
        "n_attractors": (np.array([len(c) for c in catalogues], dtype=np.int32), ("scan",)),
        "event_scan": (np.array([e.scan_index for e in events], dtype=np.int32), ("event",)),
        "event_kind": (kinds, ("event",)),
        "event_from": (np.array([e.branch_from for e in events], dtype=np.int32), ("event",)),
        "event_to": (np.array([e.branch_to for e in events], dtype=np.int32), ("event",)),
        "event_fraction": (np.array([e.fraction for e in events], dtype=np.float64), ("event",)),
    }
    for name, (values, dims) in arrays.items():
        shape = values.shape
        chunks = tuple(max(1, n) for n in shape)
        arr = root.create_array(name, shape=shape, chunks=chunks, dtype=values.dtype if values.dtype.kind != "U" else str,
                                dimension_names=dims, overwrite=True)
        if values.size:
            arr[...] = values
