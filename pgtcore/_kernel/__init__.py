"""Numba kernels, cut by stage: RK4 on a switching-aligned grid with event location at
x = +-D, the variational equations with saltation matrices, periodic orbits by shooting, and
the evidence-based classification of one cell.

  layout    named indices of every array the kernels share (model, settings, results,
            statistics, coefficients, workspace)
  cache     `kernel`: njit with a cache keyed on all the kernel's sources
  rhs       mesh coefficients, equations of motion in a regime, RK4 (state and tangents)
  events    regimes, located crossings of x = +-D, saltation of the tangents
  record    statistics over a recorded window
  linalg    norms, projections, Gaussian elimination
  step      one step / one period / runs of periods, dense and stroboscopic output
  newton    shooting, monodromy, minimal period
  classify  period of a record, Lyapunov record, invariant curves, the window's verdict
  cell      one cell's transient, orbit and verdict (stages cell_begin / cell_after between
            transient periods); batches of cells
  lockstep  cells in SIMD lockstep: lanes of one block advanced together in structure-of-
            arrays layout, a lane that crosses a contact boundary redone alone, finished
            lanes refilled with the block's next cells

Only the names below are used outside the package; the entry points called from Python
are `LiteralEntry`s (no dispatch on every call, see cache.py)."""

from . import cell, lockstep, newton, rhs, step
from .cache import LiteralEntry
from .classify import invariant_curve
from .lockstep import lockstep_period, rk4_lanes, runs_in_lanes
from .layout import *  # every index of the layout is part of the interface
from .rhs import coefficients_at

integrate_batch_serial = LiteralEntry(cell.integrate_batch_serial)
shoot_one = LiteralEntry(newton.shoot_one)
monodromy_one = LiteralEntry(newton.monodromy_one)
dense_periods = LiteralEntry(step.dense_periods)
poincare_periods = LiteralEntry(step.poincare_periods)
coefficient_table = LiteralEntry(rhs.coefficient_table)
integrate_lockstep = LiteralEntry(lockstep.integrate_lockstep)
