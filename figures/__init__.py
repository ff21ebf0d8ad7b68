"""Figures of studies (matplotlib, Agg), one module per kind of figure: drawn by the service's
PNG/SVG/PDF endpoints (service.render), coloured alike by the browser page (`branch_color`,
`RESERVED`, `response_class_color`), and used by the paper's reproduction (paper/figures.py).

`style` holds what every figure shares (colours, legends' words, `Output`, `Axis`, saving;
it sets the Agg backend); `basins`, `bifurcations` (the catalogue's, multi-section and branch
diagrams), `along_scan` (basin fractions, DSR/DIR/BDIR), `trajectories` (one cell's orbit),
`transients` (survival, lifetime), `continuation` (orbit continuation), `compare` (figures of
several studies) and `maps` (two-parameter maps) draw them. Imports pgtcore (its vocabulary)
and matplotlib, nothing of worker, service, api or paper."""

from pgtcore.vocabulary import MOTION_NAMES, TRANSIENT_LABEL, Motion, attractor_name, name_of_response

from .along_scan import RATE_PANELS, fractions, rates
from .basins import basin, color_of_label, legend_name, samples, transient_legend
from .bifurcations import EVENT_STYLE, bifurcation, branches, sections
from .compare import (CHANGE_COLORS, STUDY_MARKER, STUDY_STYLE, basin_difference, compared_bifurcation,
                      compared_fractions, response_color)
from .continuation import KIND_MARKERS, Y_RANGES, branch_limits, continued_branches, continued_curves
from .maps import (LONG_PERIOD, MAP_CLASS_COLORS, MAP_CLASS_NAMES, PERIOD_COLORS, MapPanel, draw_map, parameter_map,
                   response_class_color)
from .style import (FORMATS, MOTION, MOTION_COLOR, PALETTE, RESERVED, UNLABELLED, Axis, MaxNLocator, Output,
                    PanelError, branch_color, figure, hex_rgb, log_ticks, margins, marker_keys, panels, place_legend, plt,
                    response_name, set_heading, share, title, to_rgb)
from .trajectories import TRAJECTORY_PANELS, trajectory
from .transients import SURVIVAL_PANELS, lifetime, survival

__all__ = [
    # style: colours, legends' words, Output, Axis
    "FORMATS", "MOTION", "MOTION_COLOR", "PALETTE", "RESERVED", "UNLABELLED", "Axis", "Output", "PanelError",
    "branch_color", "figure", "hex_rgb", "log_ticks", "margins", "marker_keys", "panels", "place_legend", "response_name",
    "set_heading", "share", "title",
    # the figures and their tables
    "basin", "color_of_label", "legend_name", "samples", "transient_legend",
    "EVENT_STYLE", "bifurcation", "branches", "sections",
    "RATE_PANELS", "fractions", "rates",
    "TRAJECTORY_PANELS", "trajectory",
    "SURVIVAL_PANELS", "lifetime", "survival",
    "KIND_MARKERS", "Y_RANGES", "branch_limits", "continued_branches", "continued_curves",
    "CHANGE_COLORS", "STUDY_MARKER", "STUDY_STYLE", "basin_difference", "compared_bifurcation", "compared_fractions",
    "response_color",
    "LONG_PERIOD", "MAP_CLASS_COLORS", "MAP_CLASS_NAMES", "PERIOD_COLORS", "MapPanel", "draw_map", "parameter_map",
    "response_class_color",
    # what the figures' callers name through them: pyplot (Agg set), matplotlib's helpers, the vocabulary
    "MaxNLocator", "plt", "to_rgb", "Motion", "MOTION_NAMES", "TRANSIENT_LABEL", "attractor_name", "name_of_response",
]
