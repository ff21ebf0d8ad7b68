"""Blocks evaluate their cells in slices (one pgtcore.evaluate call each, sharing one
KnownOrbits per scan value) so that a cancel is seen between slices: the result must be
bit for bit that of one call on the whole block, and a cancelled block must stop within a
slice without writing a marker."""

from __future__ import annotations


import numpy as np

import pgtcore
from worker.run import blocks
from worker.run.blocks import evaluate_block
from worker.store import StudyStore
from worker.study import Study

SPEC = {  # omega 3.8: periodic, captured and non-periodic cells side by side (Sect. 4.2)
    "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
    "scan": {"name": "omega", "values": [3.8, 4.4]},
    "grid": {"x": {"coord": "x_s", "num": 6}, "y": {"coord": "v_s", "num": 6}},
    # the scalar kernel: the one that offers orbits between cells, what makes slicing delicate
    "integration": {"n_record": 16, "steps_per_period": 64, "transient_budget": 600, "kernel": "scalar"},  # 3 slices of <= 16
    "store": {"chunk_scan": 2, "chunk_x": 6, "chunk_y": 6},
}
FIELDS = ("poincare", "period", "motion", "reason", "dsr", "lyapunov", "final_state", "transient_periods", "captured",
          "steps", "residual", "sections")


def _compare(tmp_path, spec: dict) -> set:
    url = str(tmp_path / f"s{len(list(tmp_path.iterdir()))}.zarr")
    study = Study.from_spec(spec)
    store = StudyStore(url)
    store.create(study)
    assert evaluate_block(url, (0, 0, 0))["cells"] == 72
    root = store.group("r")
    y0 = study.initial_states(slice(0, 6), slice(0, 6))
    settings = study.spec.integration.kernel_settings()
    kinds = set()
    for k in range(2):
        whole = pgtcore.evaluate(study.params_at(k), y0, parallel=False, **settings)
        kinds |= set(whole.motion.tolist()) | {("captured", bool(c)) for c in whole.captured}
        for name in FIELDS:
            stored = root[name][k].reshape((36,) + root[name].shape[3:])
            want = whole[name][:, :, [0, 3]] if name == "poincare" else whole[name]
            np.testing.assert_array_equal(stored, want.astype(root[name].dtype), err_msg=f"{name} at scan {k}")
    return kinds


def test_fixed_method_in_one_cell_slices_is_bit_identical_to_one_evaluate_call(tmp_path, monkeypatch):
    monkeypatch.setattr(blocks, "MIN_SLICE", 1)
    monkeypatch.setattr(blocks, "SLICE_STEPS", 1)  # one cell per call: the hardest case
    spec = {**SPEC, "integration": {"method": "fixed", "n_transient": 200, "n_record": 16, "steps_per_period": 64}}
    assert len(_compare(tmp_path, spec)) >= 2  # more than one kind of cell


def test_lockstep_shooting_block_in_one_cell_slices_is_bit_identical_too(tmp_path, monkeypatch):
    monkeypatch.setattr(blocks, "MIN_SLICE", 1)
    monkeypatch.setattr(blocks, "SLICE_STEPS", 1)
    spec = {**SPEC, "integration": {**SPEC["integration"], "kernel": "lockstep"}}
    assert len(_compare(tmp_path, spec)) >= 3


def test_shooting_block_in_slices_is_bit_identical_to_one_evaluate_call(tmp_path, monkeypatch):
    monkeypatch.setattr(blocks, "MAX_SLICE", 16)  # 36 cells: slices of 16, 16 and 4
    kinds = _compare(tmp_path, SPEC)
    assert ("captured", True) in kinds and len(kinds - {("captured", True), ("captured", False)}) >= 3, kinds


def test_a_cancelled_block_stops_between_slices_without_a_marker(tmp_path, monkeypatch):
    """A cancel that arrives while a slice runs stops the block at the next slice boundary:
    counted in slices, not timed (a slice's seconds depend on the machine's load)."""
    spec = {**SPEC, "scan": {"name": "omega", "values": [4.4]}, "grid": {"x": {"coord": "x_s", "num": 8},
            "y": {"coord": "v_s", "num": 8}}, "integration": {"method": "fixed", "n_transient": 8000, "n_record": 16,
            "steps_per_period": 256}, "store": {"chunk_scan": 1, "chunk_x": 8, "chunk_y": 8}}
    url = str(tmp_path / "c.zarr")
    store = StudyStore(url)
    store.create(Study.from_spec(spec))
    assert blocks.slice_cells(Study.from_spec(spec)) < 64  # several slices
    store.request_cancel()
    assert evaluate_block(url, (0, 0, 0))["cancelled"]  # flag set before: returns before any slice
    store.clear_cancel()
    slices = []
    evaluate = blocks.pgtcore.evaluate

    def first_slice_sees_a_cancel(*args, **kwargs):
        slices.append(len(args[1]))
        if len(slices) == 1:
            store.request_cancel()  # the operator's cancel arrives while the first slice runs
        return evaluate(*args, **kwargs)

    monkeypatch.setattr(blocks.pgtcore, "evaluate", first_slice_sees_a_cancel)
    result = evaluate_block(url, (0, 0, 0))
    assert result.get("cancelled") and store.done_blocks() == set(), result
    assert len(slices) == 1 and slices[0] < 64, slices  # the first slice finished, no other began


def test_shooting_in_one_cell_slices_is_bit_identical_too(tmp_path, monkeypatch):
    """The hardest case for the transient-chaos rule: every call sees one cell, yet the block
    is settled as a whole (pgtcore.settle_batch), so verdicts and captures are the same."""
    monkeypatch.setattr(blocks, "MIN_SLICE", 1)
    monkeypatch.setattr(blocks, "SLICE_STEPS", 1)
    kinds = _compare(tmp_path, SPEC)
    assert len(kinds - {("captured", True), ("captured", False)}) >= 3, kinds


def test_slices_are_sized_from_the_transient_budget_not_the_minimum_transient():
    """n_transient 32 but a budget of 20000 periods: a cell may run 20032+ periods,
    so a slice holds the cells that fit SLICE_STEPS at that cost (one, here), not 16."""
    cheap = {**SPEC, "integration": {"n_transient": 32, "transient_budget": 64, "n_record": 16,
                                     "steps_per_period": 128}}
    costly = {**SPEC, "integration": {"n_transient": 32, "transient_budget": 20000, "n_record": 16,
                                      "steps_per_period": 128, "kernel": "scalar"}}
    study = Study.from_spec(costly)
    worst = study.worst_case_periods() * int(study.steps_per_period().max())
    assert blocks.slice_cells(study) == max(1, blocks.SLICE_STEPS // worst) <= 2
    assert blocks.slice_cells(study) * worst <= max(worst, blocks.SLICE_STEPS)  # a slice ends within SLICE_STEPS
    assert blocks.slice_cells(Study.from_spec(cheap)) > 16
    # on the lockstep kernel a slice is at least one group of lanes (fewer would run the scalar period)
    lanes = pgtcore.Integration().lanes
    costly["integration"] = {**costly["integration"], "kernel": "lockstep"}
    assert blocks.slice_cells(Study.from_spec(costly)) == lanes
