"""What every query stands on: a store opened in its generic axes (`open_study`) or as the
view (`dataset`), a grid value found from a query's value (`nearest_index`), the errors a
query answers with, and each label's branch along the scan."""

from __future__ import annotations

import numpy as np
import xarray as xr

from api import views
from pgtcore.errors import FieldError


# labels + RESERVED_OFFSET >= 0 for every label, the reserved ones (-4..-1, api's copy of
# pgtcore.vocabulary's: a query needs no Numba) first
RESERVED_OFFSET = -min(views.RESERVED_LABELS)
NO_BRANCH = -RESERVED_OFFSET - 1  # a computed label without a branch
# pgtcore.vocabulary's TRANSIENT_LABEL (a chaotic transient past its horizon), from api's copy
TRANSIENT = min(views.RESERVED_LABELS)


class OutOfGrid(FieldError, LookupError):
    """A query value outside the study's grid (the service answers 422 naming `field`)."""

    location = ("query",)


class NotComputed(LookupError):
    """Nothing is computed yet where the query looks (the service answers 409)."""


def open_study(store: str | xr.Dataset) -> xr.Dataset:
    """The store with its generic axes (dims scan, x, y; the spec decoded in attrs["spec"]),
    for code that works on any study: a store of format 4 or a view is taken back to those
    names, an older store is opened as it was written."""
    return views.unnamed(store if isinstance(store, xr.Dataset) else xr.open_zarr(store))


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


def branch_of_labels(ds: xr.Dataset) -> np.ndarray:
    """(scan, label + RESERVED_OFFSET) -> branch lookup: columns 0..3 are the reserved labels
    -4..-1 (their own codes); NO_BRANCH where a computed label has no branch."""
    labels = ds.attractor_label.values if "attractor_label" in ds else np.zeros(0, int)
    top = int(labels.max()) + 1 if len(labels) else 0
    table = np.full((ds.sizes["scan"], top + RESERVED_OFFSET), NO_BRANCH, dtype=np.int32)
    table[:, :RESERVED_OFFSET] = np.arange(-RESERVED_OFFSET, 0)
    if len(labels):
        table[ds.attractor_scan.values, labels + RESERVED_OFFSET] = ds.attractor_branch.values
    return table


def branch_at(table: np.ndarray, k: int, labels: np.ndarray | int) -> np.ndarray:
    """The branches of `labels` at scan index k (reserved labels map to themselves)."""
    col = np.asarray(labels) + RESERVED_OFFSET
    return np.where(col < table.shape[1], table[k, np.clip(col, 0, table.shape[1] - 1)], NO_BRANCH)


def _study_of(ds: xr.Dataset):
    from ..study import Study

    return Study.from_spec(ds.attrs["spec"])
