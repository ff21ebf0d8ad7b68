"""The operator's cost limits, checked when a study is submitted (before anything runs)."""

from __future__ import annotations

from worker.study import SpecError, Study

from .settings import Settings


def steps_per_cell(study: Study) -> int:
    integ = study.spec.integration
    return (integ.n_transient + integ.n_record) * integ.steps_per_period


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
        raise SpecError("grid", f"the study has {n} cells; this service allows at most {settings.max_cells} "
                                "(operator setting PGT_MAX_CELLS)")
    steps = steps_per_cell(study)
    if steps > settings.max_steps_per_cell:
        raise SpecError("integration.steps_per_period",
                        f"(n_transient + n_record) x steps_per_period = {steps} steps per cell; at most "
                        f"{settings.max_steps_per_cell} (PGT_MAX_STEPS_PER_CELL)")
    if n * steps > settings.max_total_steps:
        raise SpecError("integration", f"{n} cells x {steps} steps = {n * steps:.3g} steps; at most "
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


def trajectory_steps(spec: dict, periods: int) -> int:
    return periods * int(spec.get("integration", {}).get("steps_per_period", 256))
