"""The study store: one Zarr (format 3) group per study, readable with xarray.open_zarr.

Since store format 4 the store is written in the study's own names, the view of
`api.views.named`: the scan dimension after the scanned parameter (`omega`), the grid axes
after their state coordinates (`x_s1`, `v_s1`), index coordinates on `record`, `state`, ...,
CF attributes (`Conventions`, `long_name`, `units`, `flag_values`/`flag_meanings`) and every
root attribute storable in NetCDF (mappings as JSON text: `spec_json`, ...). So `xr.open_zarr`
of the store, or of the service's `/zarr`, shows what the client shows, and `to_netcdf` takes
it as it is. The writers address arrays by variable name only; `worker.queries.open_study`
gives readers the generic axes `scan`, `x`, `y` back (`api.views.unnamed`).

Arrays are chunked like the study's blocks, so every task writes whole chunks of its own
(chunk-aligned, idempotent). Block completion is recorded as one small marker object per
block under `progress/`, written after the block's data: a crash between the two only
recomputes that block.

The store's code lives in modules by concern, and its public names are all importable from
here: `schema` (format version, cell variables, CF attributes), `files` (the file system),
`layout` (the arrays and coordinates a spec implies), `progress` (markers, sampling rounds,
cancellation), `integrity` (the seal and `verify`), `migration` (older formats) and
`study_store` (`StudyStore`, made of the three parts above).
"""

from __future__ import annotations

from .integrity import Verification
from .layout import coordinate_names, root_attributes, scan_coordinates
from .migration import migrate
from .schema import (CELL_DIMS, CELL_VARIABLES, CHECKSUMS, CREATING, FINISHED_EVIDENCE, FLAGGED, FORMAT_VERSION,
                     INDEX_COORDS, POSTPROCESSED, SAME_CELLS, SECTION_FIELDS, UNITS, code_version, variable_attrs,
                     zarr_attrs)
from .study_store import StudyStore

__all__ = [
    # the store
    "StudyStore", "Verification", "migrate",
    # what it holds: format, cell variables, bookkeeping objects, CF attributes
    "FORMAT_VERSION", "SAME_CELLS", "CELL_DIMS", "CELL_VARIABLES", "FLAGGED", "SECTION_FIELDS", "POSTPROCESSED",
    "CHECKSUMS", "CREATING", "FINISHED_EVIDENCE", "INDEX_COORDS", "UNITS", "code_version", "variable_attrs",
    "zarr_attrs",
    # its layout
    "root_attributes", "scan_coordinates", "coordinate_names",
]
