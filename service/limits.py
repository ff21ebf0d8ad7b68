"""The operator's cost limits, checked when a study is submitted (before anything runs)."""

from __future__ import annotations

import numpy as np

from worker.study import SpecError, Study

from .settings import Settings


# Every count below is a Python integer (exact at any size) built from the Python ints of
# Study.steps_per_period: numpy's int64 wrapped around for omega -> 0 and let such a study
# through the check.


def total_steps(study: Study) -> int:
    """Worst case RK4 steps of the study: every cell to its budget at its own scan value."""
    _, nx, ny = study.shape
    return nx * ny * int(study.worst_case_periods()) * sum(int(v) for v in study.steps_per_period())


def steps_per_cell(study: Study) -> int:
    """Worst case RK4 steps of one cell: the whole transient budget (every cell left
    undetermined) plus a recorded window with its tangent, at the scan value with the most
    steps per period (the step follows the fastest natural period, so small omega costs
    more per period). Typical cells resolve far earlier (bench/orbits.py)."""
    return int(study.worst_case_periods()) * max(int(v) for v in study.steps_per_period())


def block_cells(study: Study) -> int:
    """Cells one task integrates: a chunk, or a whole column along the scan in continuation
    mode (one task follows the cells through every scan value)."""
    cs, cx, cy = study.chunks
    if study.spec.mode == "continuation":
        return study.shape[0] * cx * cy
    return cs * cx * cy


def block_memory(study: Study) -> int:
    """Estimated peak bytes of one block on a worker: the kernel's result for one scan value
    (full-state Poincare points, twice: result and copy) plus the block's stored arrays,
    which it holds for a whole scan chunk before writing them."""
    cs, cx, cy = study.chunks
    cells = cx * cy
    integ = study.spec.integration
    state = 4 * study.base.n_planets
    kernel = cells * (integ.n_record * state * 8 * 2 + state * 8 * 4)
    per_value = cells * (integ.n_record * len(study.spec.store.poincare_coords) * 8 + state * 8
                         + 2 * study.base.n_planets * 4 + 20 * 8)
    return kernel + cs * per_value * 2


def check(study: Study, settings: Settings) -> None:
    """Raise SpecError naming the field that makes the study exceed a limit."""
    n = study.spec.n_cells
    if n > settings.max_cells:
        smp = study.spec.samples
        where = "grid" if smp is None else ("samples.n" if smp.n is not None else "samples.max_samples")
        raise SpecError(where, f"the study has {n} cells; this service allows at most {settings.max_cells} "
                               "(operator setting PGT_MAX_CELLS)")
    steps = steps_per_cell(study)
    if steps > settings.max_steps_per_cell:
        raise SpecError("integration.steps_per_period",
                        f"worst case {steps} RK4 steps per cell (transient budget + record, at the most steps "
                        f"per period of the scan); at most "
                        f"{settings.max_steps_per_cell} (PGT_MAX_STEPS_PER_CELL)")
    total = total_steps(study)
    if total > settings.max_total_steps:  # an int against a float: exact comparison in Python
        raise SpecError("integration", f"{n} cells: {total:.3g} RK4 steps in the worst case; at most "
                                       f"{settings.max_total_steps:.3g} per study (PGT_MAX_TOTAL_STEPS)")
    per_block = block_cells(study) * steps
    if per_block > settings.max_block_steps:
        raise SpecError("store", f"one block is {per_block:.3g} steps; at most {settings.max_block_steps:.3g} "
                                 "(PGT_MAX_BLOCK_STEPS): use smaller chunk_scan/chunk_x/chunk_y")
    mem = block_memory(study)
    if mem > settings.max_block_memory:
        raise SpecError("store", f"one block needs ~{mem / 2**20:.0f} MiB on a worker; at most "
                                 f"{settings.max_block_memory / 2**20:.0f} MiB (PGT_MAX_BLOCK_MEMORY): "
                                 "use smaller chunks")


def trajectory_steps(spec: dict, periods: int, scan: float | None = None, transient: bool = False, *,
                     study: Study | None = None, index: int | None = None) -> int:
    """Worst case RK4 steps of one /trajectory request: `periods` integrated densely from the
    stored final state, and with `transient` the cell's stored transient replayed (its whole
    budget and last record at worst), at the scan value asked for (the nearest one; without
    it, the costliest of the scan). `study` and `index` (the scan value's index): the spec's
    Study and the value resolved where the caller has them."""
    study = Study.from_spec(spec) if study is None else study
    spp = study.steps_per_period()
    if index is not None:
        k = index
    else:
        k = int(np.abs(study.scan_values - scan).argmin()) if scan is not None else int(spp.argmax())
    return ((int(study.worst_case_periods()) if transient else 0) + int(periods)) * int(spp[k])
