"""Bounded trajectories: a long dense series is integrated piece by piece and
decimated, with the same steps as one call, and what comes back has at most the points
asked for whatever the periods and steps per period."""

from __future__ import annotations

import numpy as np

import pgtcore
from worker import queries
from worker.queries import trajectories
from worker.study import Study

from helpers import SMALL_SPEC


def _setup():
    study = Study.from_spec(SMALL_SPEC)
    params = study.params_at(0)
    settings = study.spec.integration.kernel_settings()
    state = pgtcore.stroboscopic(params, study.initial_states(slice(0, 1), slice(0, 1)), 40, **settings)[-1]
    return study, params, settings, state


def test_pieces_give_the_steps_of_one_call(monkeypatch):
    study, params, settings, state = _setup()
    spp = int(study.steps_per_period()[0])
    T = 2 * np.pi / params.omega
    t, series = pgtcore.dense_series(params, state[None, :], 12, t0=3 * T, **settings)
    monkeypatch.setattr(trajectories, "TRAJECTORY_PIECE_STEPS", 5 * spp)  # 12 periods in pieces of 5, 5, 2
    pieces = queries.dense_decimated(params, state, 12, 3 * T, spp, 10**9, settings)
    assert pieces["stride"] == 1 and pieces["integrated"] == len(t)
    np.testing.assert_allclose(pieces["t"], t, rtol=0, atol=1e-9 * T)
    # the chained periods start from the state the last one ended on: the same steps up to rounding of t
    np.testing.assert_allclose(pieces["series"], series, rtol=0, atol=1e-9)
    marks = np.searchsorted(t, 3 * T + T * np.arange(1, 13) - 1e-9 * T)
    np.testing.assert_allclose(pieces["marks"], series[marks], rtol=0, atol=1e-9)


def test_the_points_kept_are_bounded_and_the_poincare_points_whole():
    study, params, settings, state = _setup()
    spp = int(study.steps_per_period()[0])
    whole = queries.dense_decimated(params, state, 64, 0.0, spp, 10**9, settings)
    few = queries.dense_decimated(params, state, 64, 0.0, spp, 500, settings)
    assert len(few["t"]) <= 500 and few["stride"] == -(-64 * spp // 500)
    np.testing.assert_array_equal(few["t"], whole["t"][::few["stride"]])
    np.testing.assert_array_equal(few["marks"], whole["marks"])
    assert len(few["marks"]) == 64
