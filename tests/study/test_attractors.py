"""Attractor labelling, branches and basin metrics on synthetic data with known answers."""

import numpy as np
import pytest

from worker.attractors import (UNBOUNDED_LABEL, UNDETERMINED_LABEL, Continuation, basin_entropy, bifurcation_type,
                               label_cells, link_scan)

R, C = 16, 2
ORBIT_A = np.array([[1.10, 0.02], [1.04, -0.03]])  # period 2
ORBIT_B = np.array([[1.07, 0.01]])  # period 1


def synthetic(nx=20, ny=10, seed=0):
    """Left half of the grid converges to A (period 2, random phase), right half to B; the
    basins are known exactly."""
    rng = np.random.default_rng(seed)
    cells = nx * ny
    P = np.empty((cells, R, C))
    period = np.empty(cells, dtype=int)
    truth = np.empty(cells, dtype=int)
    for c in range(cells):
        i = c // ny
        if i < nx // 2:
            shift = rng.integers(2)
            P[c] = np.array([ORBIT_A[(k + shift) % 2] for k in range(R)]) + 1e-8 * rng.standard_normal((R, C))
            period[c], truth[c] = 2, 0
        else:
            P[c] = ORBIT_B[0] + 1e-8 * rng.standard_normal((R, C))
            period[c], truth[c] = 1, 1
    motion = np.ones(cells, dtype=int)
    return P, period, motion, truth


def test_known_basins_are_recovered():
    P, period, motion, truth = synthetic()
    labels, catalogue = label_cells(P, period, motion)
    assert len(catalogue) == 2
    fractions = sorted(a.cells / len(labels) for a in catalogue)
    assert fractions == [0.5, 0.5]
    # one label per true basin, whatever the phase of the period-2 points
    assert len(np.unique(labels[truth == 0])) == 1 and len(np.unique(labels[truth == 1])) == 1
    assert labels[truth == 0][0] != labels[truth == 1][0]


def test_labels_do_not_depend_on_cell_order():
    P, period, motion, _ = synthetic(seed=1)
    labels, _ = label_cells(P, period, motion)
    perm = np.random.default_rng(5).permutation(len(P))
    shuffled, _ = label_cells(P[perm], period[perm], motion[perm])
    assert np.array_equal(shuffled, labels[perm])


def test_unbounded_and_chaotic_clouds():
    rng = np.random.default_rng(2)
    n = 64  # chaotic clouds want the default record length
    cloud = lambda: np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-2, 2, n)])  # noqa: E731
    P = np.stack([cloud() for _ in range(6)] + [cloud() + 10.0 for _ in range(4)] + [np.full((n, C), np.nan)])
    motion = np.array([3] * 10 + [4])
    period = np.zeros(11, dtype=int)
    labels, catalogue = label_cells(P, period, motion)
    assert labels[-1] == UNBOUNDED_LABEL
    assert len(np.unique(labels[:6])) == 1 and len(np.unique(labels[6:10])) == 1 and labels[0] != labels[6]


def test_basin_entropy_of_known_maps():
    uniform = np.zeros((20, 20), dtype=int)
    assert basin_entropy(uniform) == (0.0, 0.0)
    checker = (np.indices((20, 20)).sum(axis=0) % 2).astype(int)  # every box 13/12 split
    s_b, s_bb = basin_entropy(checker, box=5)
    p = np.array([13, 12]) / 25
    assert s_b == pytest.approx(-(p * np.log(p)).sum(), rel=1e-3) and s_bb == pytest.approx(s_b)
    halves = np.zeros((20, 20), dtype=int)
    halves[:, 10:] = 1  # the boundary falls between boxes: no mixed box
    assert basin_entropy(halves, box=5) == (0.0, 0.0)


def test_undetermined_cells_are_no_attractor():
    P, period, motion, _ = synthetic()
    motion = motion.copy()
    motion[:3] = 0  # undetermined
    labels, catalogue = label_cells(P, period, motion)
    assert (labels[:3] == UNDETERMINED_LABEL).all()
    assert sum(a.cells for a in catalogue) == len(P) - 3


def _two_values(moves):
    """Value 0: A (left half, period 2) and B (right half, period 1). Value 1: built by
    `moves(P1, period1, truth)`. Returns catalogues and labels of both values."""
    P, period, motion, truth = synthetic()
    lab0, cat0 = label_cells(P, period, motion)
    P1, period1 = P.copy(), period.copy()
    moves(P1, period1, truth)
    lab1, cat1 = label_cells(P1, period1, motion)
    return (cat0, lab0), (cat1, lab1), truth


def _by_period(cat, period):
    return next(a for a in cat if a.period == period)


def test_a_moving_basin_boundary_is_no_bifurcation():
    def moves(P1, period1, truth):
        for c in np.flatnonzero(truth == 0)[:20]:  # A's boundary cells now go to B
            P1[c] = ORBIT_B[0]
            period1[c] = 1
    (cat0, lab0), (cat1, lab1), _ = _two_values(moves)
    a0, b0, a1, b1 = _by_period(cat0, 2), _by_period(cat0, 1), _by_period(cat1, 2), _by_period(cat1, 1)
    cont = {a0.label: Continuation(a1.label, "newton"), b0.label: Continuation(b1.label, "newton")}
    events = link_scan([cat0, cat1], [lab0, lab1], [cont])
    assert [e.kind for e in events] == ["basin-change"]
    assert events[0].fraction == pytest.approx(20 / 100) and events[0].response_from == a0.response
    assert (a1.response, b1.response) == (a0.response, b0.response)


def test_a_new_response_in_part_of_a_basin_is_an_incomplete_bifurcation():
    orbit_c = np.array([[1.2, 0.1], [0.9, -0.1], [1.0, 0.2]])

    def moves(P1, period1, truth):
        for c in np.flatnonzero(truth == 1)[::2]:
            P1[c] = np.array([orbit_c[k % 3] for k in range(R)])
            period1[c] = 3
    (cat0, lab0), (cat1, lab1), _ = _two_values(moves)
    a0, b0 = _by_period(cat0, 2), _by_period(cat0, 1)
    a1, b1, c1 = _by_period(cat1, 2), _by_period(cat1, 1), _by_period(cat1, 3)
    cont = {a0.label: Continuation(a1.label, "newton"), b0.label: Continuation(b1.label, "newton")}
    events = link_scan([cat0, cat1], [lab0, lab1], [cont])
    assert [e.kind for e in events] == ["incomplete"]
    e = events[0]
    assert (e.response_from, e.response_to) == (b0.response, c1.response)
    assert e.fraction == pytest.approx(0.5) and e.basin_share == pytest.approx(0.5) and e.type == "topology"
    assert c1.branch not in (a0.branch, b0.branch)  # an incomplete bifurcation starts a branch


def test_a_change_for_every_initial_value_is_a_complete_bifurcation():
    orbit_a4 = np.array([[1.11, 0.02], [1.04, -0.03], [1.09, 0.025], [1.045, -0.035]])

    def moves(P1, period1, truth):
        for c in np.flatnonzero(truth == 0):
            P1[c] = np.array([orbit_a4[k % 4] for k in range(R)])
            period1[c] = 4
    (cat0, lab0), (cat1, lab1), _ = _two_values(moves)
    a0, b0 = _by_period(cat0, 2), _by_period(cat0, 1)
    a4, b1 = _by_period(cat1, 4), _by_period(cat1, 1)
    kind, m = bifurcation_type(np.array([-0.97, 0.5]), np.array([-1.04 + 0j, 0.4]))
    cont = {a0.label: Continuation(None, "newton", kind, "the continued orbit is unstable", m),
            b0.label: Continuation(b1.label, "newton")}
    events = link_scan([cat0, cat1], [lab0, lab1], [cont])
    assert [(e.kind, e.type) for e in events] == [("complete", "period-doubling")]
    assert events[0].fraction == 1.0 and events[0].response_to == a4.response
    assert a4.branch == a0.branch and a4.response != a0.response  # the branch goes on with a new response


def test_bifurcation_types_from_multipliers():
    assert bifurcation_type(np.array([0.5]), np.array([1.02 + 0j]))[0] == "fold"
    assert bifurcation_type(np.array([0.5]), np.array([0.9 + 0.5j, 0.9 - 0.5j]))[0] == "neimark-sacker"
    assert bifurcation_type(np.array([-0.99 + 0j]), None)[0] == "period-doubling"  # Newton lost it just after
    assert bifurcation_type(np.array([0.3 + 0j]), None, grazing=True)[0] == "grazing"
    assert bifurcation_type(np.array([0.3 + 0j]), None)[0] == ""  # far from the circle: no type claimed
