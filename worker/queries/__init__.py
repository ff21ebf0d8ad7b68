"""Read-side queries on a study store (used by the service; usable from Python).

What they return as xarray objects is in the view of `api.views` (dimensions named after
what they hold: `omega`, `x_s1`, `v_s1`, ...; NetCDF-safe attrs); `open_study` gives the
readers inside this package and the service the generic axes (dims `scan`, `x`, `y`).

The queries live in modules by what they ask, and are all importable from here:
`common` (opening a store, grid values, errors, branches of labels), `basins` (slices at one
scan value), `bifurcations` (Poincare points along the scan), `rates` (DSR, DIR, BDIR),
`catalogues` (the attractor catalogue, branches, events), `basin_fractions`, `fates` (chaotic
sets, escape rates, survival), `trajectories` (one stored cell), `continuation` (the orbit
continuation's results), `maps` (two-parameter maps), `comparisons` (studies side by side) and
`exports` (take-away files)."""

from __future__ import annotations

from .basin_fractions import asymptotic_fractions, basin_stability, fractions
from .basins import basin, basin_catalogue, lifetime_map, sampled_states
from .bifurcations import attractor_diagram, attractor_points, bifurcation, coloured_bifurcation, sections
from .catalogues import EVENT_COLUMNS, branch_nodes, catalogue, catalogue_table, events
from .common import (NO_BRANCH, RESERVED_OFFSET, TRANSIENT, NotComputed, OutOfGrid, branch_at, branch_of_labels,
                     dataset, nearest_index, open_study)
from .comparisons import (CHANGE_FLAGS, basin_difference, compare_bifurcation, compare_fractions, on_slices,
                          same_grid)
from .continuation import orbit_continuation
from .exports import NETCDF_ENGINE, table_view, write_netcdf
from .fates import ESCAPE_COLUMNS, escape_rates, fate_exits, fate_sets, fractions_at, survival
from .maps import (MAP_VIEWS, RESPONSE_CODES, NotAMap, map_curves, map_slice, parameter_map, response_codes,
                   slice_index, slice_spec)
from .rates import dsr_curve, rate_curves
from .trajectories import (TRAJECTORY_PIECE_STEPS, TRAJECTORY_POINTS, TRAJECTORY_VARIABLES, cell_trajectory,
                           dense_decimated, motion_name, spectrum)

__all__ = [
    # opening a store, grid values, errors, branches of labels
    "open_study", "dataset", "nearest_index", "OutOfGrid", "NotComputed", "RESERVED_OFFSET", "NO_BRANCH",
    "TRANSIENT", "branch_of_labels", "branch_at",
    # slices at one scan value
    "basin", "basin_catalogue", "sampled_states", "lifetime_map",
    # along the scan: Poincare points, rates, the catalogue and its events
    "bifurcation", "sections", "attractor_points", "attractor_diagram", "coloured_bifurcation",
    "dsr_curve", "rate_curves",
    "catalogue", "catalogue_table", "branch_nodes", "EVENT_COLUMNS", "events",
    # basin fractions and fates
    "fractions", "asymptotic_fractions", "basin_stability",
    "fate_sets", "fate_exits", "fractions_at", "ESCAPE_COLUMNS", "escape_rates", "survival",
    # one stored cell
    "TRAJECTORY_VARIABLES", "TRAJECTORY_PIECE_STEPS", "TRAJECTORY_POINTS", "motion_name", "spectrum",
    "dense_decimated", "cell_trajectory",
    # the orbit continuation, two-parameter maps, comparisons
    "orbit_continuation",
    "RESPONSE_CODES", "MAP_VIEWS", "NotAMap", "response_codes", "parameter_map", "map_curves", "map_slice",
    "slice_index", "slice_spec",
    "CHANGE_FLAGS", "on_slices", "compare_fractions", "compare_bifurcation", "same_grid", "basin_difference",
    # take-away files
    "NETCDF_ENGINE", "write_netcdf", "table_view",
]
