"""Attractor labelling, branches and basin metrics on synthetic data with known answers."""

import numpy as np
import pytest

from worker.attractors import UNBOUNDED_LABEL, basin_entropy, label_cells, link_branches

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


def test_branches_and_complete_incomplete_bifurcations():
    P, period, motion, truth = synthetic()
    lab0, cat0 = label_cells(P, period, motion)
    # next scan value: B persists in half of its basin, the rest goes to a new period-3 orbit C
    P1, period1 = P.copy(), period.copy()
    orbit_c = np.array([[1.2, 0.1], [0.9, -0.1], [1.0, 0.2]])
    moved = np.flatnonzero(truth == 1)[::2]
    for c in moved:
        P1[c] = np.array([orbit_c[k % 3] for k in range(R)])
        period1[c] = 3
    # ... and A period-doubles in its whole basin (a complete bifurcation)
    a_cells = np.flatnonzero(truth == 0)
    orbit_a4 = np.array([[1.11, 0.02], [1.04, -0.03], [1.09, 0.025], [1.045, -0.035]])
    for c in a_cells:
        P1[c] = np.array([orbit_a4[k % 4] for k in range(R)])
        period1[c] = 4
    lab1, cat1 = label_cells(P1, period1, motion)
    events = link_branches([cat0, cat1], [lab0, lab1])
    kinds = sorted(e.kind for e in events)
    assert "incomplete" in kinds and "new-branch" in kinds
    b_branch = next(a.branch for a in cat0 if a.period == 1)
    inc = next(e for e in events if e.kind == "incomplete")
    assert inc.branch_from == b_branch and inc.fraction == pytest.approx(0.5)
    # the period-4 orbit continues A's branch (nearest set); no cell kept A: complete
    a_branch = next(a.branch for a in cat0 if a.period == 2)
    assert next(a.branch for a in cat1 if a.period == 4) == a_branch
    assert any(e.kind == "complete" and e.branch_from == a_branch for e in events)
