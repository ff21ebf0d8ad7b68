"""Helpers shared by the campaign and service tests."""

from __future__ import annotations

import pgtcore
from worker.study import Study


def direct(spec: dict, k: int) -> pgtcore.Evaluation:
    """pgtcore.evaluate on every initial value of `spec` at scan index k, without Dask or a store."""
    study = Study.from_spec(spec)
    _, nx, ny = study.shape
    y0 = study.initial_states(slice(0, nx), slice(0, ny))
    integ = study.spec.integration
    return pgtcore.evaluate(study.params_at(k), y0, n_transient=integ.n_transient, n_record=integ.n_record,
                            steps_per_period=integ.steps_per_period, early_stop=integ.early_stop)
