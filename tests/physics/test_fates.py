"""Fates past the predictability horizon: on an open tent map whose chaotic saddle has a known
escape rate and two exits of known probabilities, the followed sample recovers both within
their stated errors, cells that escape before their horizon keep their exact labels, and the
basin fractions as t -> infinity match the map's; the sets are told apart by where they lie."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pgtcore
from pgtcore import _kernel as K
from pgtcore import torus
from pgtcore.survival import (PRECISION_EFOLDS, FateRule, chaotic_sets, escape_rate, follow_mask, horizon_periods,
                              settle_verdicts)
from pgtcore.vocabulary import TRANSIENT_LABEL, UNDETERMINED_LABEL, Fate
from worker.attractors import asymptotic_fractions, fractions_at, resolve_fates, wilson

RECORD = 64  # iterations of a record, as the kernel's n_record


class TentBlock:
    """Cells of the open tent map x -> s min(x, 1 - x) from uniform x0, as a block of cells
    for settle_verdicts: a cell "escapes" (is captured) when its image leaves [0, 1], through
    the left part of the gap (x < cut: exit 1) or the right part (exit 2), stored as its
    period. Its record is the last RECORD iterates (x, the iterate before). The saddle's
    exponent is ln s per iteration, its escape rate ln(s / 2) exactly, and from uniform
    initial values the density on the surviving set stays uniform, so every escape falls in
    the gap (1/s, 1 - 1/s) uniformly: P(exit 1) = (cut - 1/s) / (1 - 2/s) at any time."""

    def __init__(self, slope: float, cells: int, cut_share: float, seed: int) -> None:
        self.slope = slope
        gap = (1 / slope, 1 - 1 / slope)
        self.cut = gap[0] + cut_share * (gap[1] - gap[0])
        self.x = np.random.default_rng(seed).uniform(0.0, 1.0, cells)
        self.hist = np.zeros((cells, RECORD + 1))
        self.motion = np.full(cells, K.M_CHAOTIC, dtype=np.int8)
        self.reason = np.zeros(cells, dtype=np.int8)
        self.period = np.zeros(cells, dtype=np.int64)
        self.times = np.zeros(cells, dtype=np.int64)
        self.lyapunov = np.full(cells, math.log(slope))
        self.lyapunov_err = np.full(cells, 0.01 * math.log(slope))
        self.advance(np.arange(cells), 0, RECORD)

    def advance(self, rows: np.ndarray, now: int, target: int) -> None:
        for _ in range(now, target):
            alive = rows[self.motion[rows] == K.M_CHAOTIC]
            if not alive.size:
                break
            before = self.x[alive]
            after = self.slope * np.minimum(before, 1.0 - before)
            out = after > 1.0
            gone = alive[out]
            self.motion[gone] = K.M_PERIODIC
            self.period[gone] = np.where(before[out] < self.cut, 1, 2)
            self.times[gone] += 1
            stay = alive[~out]
            self.x[stay] = after[~out]
            self.times[stay] += 1
            self.hist[stay] = np.roll(self.hist[stay], -1, axis=1)
            self.hist[stay, -1] = after[~out]
        chaotic = rows[self.motion[rows] == K.M_CHAOTIC]
        self.times[chaotic] = target

    def settle(self, share: float, budget: int = 4000) -> FateRule:
        rule = FateRule(lyapunov=self.lyapunov, lyapunov_err=self.lyapunov_err, x=self.hist[:, 1:],
                        v=self.hist[:, :-1], period_length=1.0, record=RECORD, share=share)
        settle_verdicts(self.motion, self.reason, self.period, self.times, budget, 0.0, self.advance, rule)
        return rule


def test_the_horizon_is_ln_of_machine_epsilon_over_the_lower_exponent():
    h = horizon_periods(np.array([0.3, 0.3, 0.0, 0.01]), np.array([0.0, 0.05, 0.01, np.inf]))
    assert h[0] == pytest.approx(PRECISION_EFOLDS / 0.3) and PRECISION_EFOLDS == pytest.approx(52 * math.log(2))
    assert h[1] == pytest.approx(PRECISION_EFOLDS / 0.2)
    assert np.isinf(h[2:]).all()  # no positive lower bound on lambda: no horizon


def test_sets_are_told_apart_by_where_their_records_lie():
    rng = np.random.default_rng(1)
    a = np.column_stack([rng.uniform(-1.0, -0.9, 20), rng.uniform(0.9, 1.0, 20)])  # x range of set A
    b = np.column_stack([rng.uniform(2.0, 2.1, 10), rng.uniform(2.9, 3.0, 10)])
    boxes = np.vstack([np.column_stack([a, -a[:, ::-1]]), np.column_stack([b, b])])
    ids = chaotic_sets(boxes)
    assert (ids[:20] == 0).all() and (ids[20:] == 1).all()
    # a box overlapping both by less than the threshold joins neither
    far = chaotic_sets(np.vstack([boxes, [[0.95, 2.05, 0.5, 0.6]]]))
    assert len(np.unique(far)) == 3


def test_followed_cells_spread_evenly():
    for share in (0.01, 0.05, 0.3):
        chosen = follow_mask(np.arange(10_000), share)
        assert abs(chosen.mean() - share) < 2e-3  # low discrepancy: error ~ log(n) / n, not 1 / sqrt(n)


# the shallower map (2.05: 20 % still on the saddle at the first stage, 22 s) in `make test-slow`;
# the steeper one keeps the escape rate and the exit share in make test
@pytest.mark.parametrize("slope,cut_share,share", [pytest.param(2.05, 0.3, 0.05, marks=pytest.mark.slow),
                                                   (2.1, 0.8, 0.15)])
def test_an_open_tent_map_gives_its_escape_rate_and_exit_distribution(slope, cut_share, share):
    """20,000 cells; the horizon ln(2^52) / (0.98 ln s) ~ 50 iterations is passed at the first
    stage (64), where (2 / s)^64 (20 %, 4 %) are still on the saddle; a share of those is
    followed to escape, the rest stop. kappa and the exit share come back within 3 standard errors of ln(s / 2) and
    of the cut, and every cell that escaped before its horizon keeps its own exit."""
    block = TentBlock(slope, 20_000, cut_share, seed=3)
    early = block.motion == K.M_PERIODIC  # escaped within the first record: before the horizon
    early_exit = block.period.copy()
    rule = block.settle(share=share)
    assert (rule.fate[early] == Fate.PREDICTABLE).all()
    assert np.array_equal(block.period[early], early_exit[early])
    followed, stopped = rule.fate == Fate.FOLLOWED, rule.fate == Fate.STOPPED
    assert followed.sum() > 100 and stopped.sum() > 4 * followed.sum()
    assert (block.motion[stopped] == K.M_UNDETERMINED).all()
    assert (block.reason[stopped] == pgtcore.Reason.PAST_HORIZON).all()
    assert (block.times[stopped] == RECORD).all()  # stopped where they passed their horizon
    assert (block.motion[followed] == K.M_PERIODIC).all()  # followed to escape within the budget

    rate = escape_rate(block.times, block.motion == K.M_PERIODIC, start=RECORD)
    assert rate.at_risk == followed.sum()  # the stopped cells are censored at their stop
    assert abs(rate.kappa - math.log(slope / 2)) < 3 * rate.err

    labels = np.where(block.motion == K.M_PERIODIC, block.period - 1, UNDETERMINED_LABEL)
    boxes = np.column_stack([block.hist[:, 1:].min(1), block.hist[:, 1:].max(1), block.hist[:, :-1].min(1),
                             block.hist[:, :-1].max(1)])
    boxes[rule.fate == Fate.PREDICTABLE] = np.nan
    new, exit_label, sets = resolve_fates(labels, rule.fate, rule.boxes, block.motion, times=block.times,
                                          entry=rule.entry)
    assert len(sets) == 1 and sets[0].cells == followed.sum() + stopped.sum()
    assert (rule.entry[followed | stopped] == RECORD).all() and (rule.entry[early] == -1).all()
    # the set's own escape rate, each followed cell at risk from its entry: the saddle's ln(s / 2)
    kappa = sets[0].escape
    assert kappa is not None and kappa.escapes == followed.sum()
    assert abs(kappa.kappa - math.log(slope / 2)) < 3 * kappa.err
    assert np.array_equal(new[early], labels[early])
    assert (new[followed | stopped] == TRANSIENT_LABEL).all()
    assert np.array_equal(exit_label[followed], labels[followed]) and (exit_label[~followed] == -1).all()
    m = sets[0].escapes
    share_left = sets[0].share(0)
    assert abs(share_left - cut_share) < 3 * math.sqrt(cut_share * (1 - cut_share) / m)
    low, high = wilson(sets[0].exits[0], m)
    assert low < share_left < high
    # as t -> infinity every cell escapes, uniformly over the gap: exit 1 takes cut_share of all
    f, err = asymptotic_fractions(new, sets, [0, 1, UNDETERMINED_LABEL])
    assert abs(f[0] - cut_share) < 3 * err[0] and abs(f[1] - (1 - cut_share)) < 3 * err[1]
    assert f[2] == 0.0 and f[0] + f[1] == pytest.approx(1.0)
    # at a finite time T, what T iterations of every cell would give: (2 / s)^T of the uniform
    # initial values are still on the saddle (each iteration keeps 2 / s of the measure,
    # uniformly), the rest escaped through exit 1 with probability cut_share
    for periods in (100, 200):
        f, err, on_set, on_set_err = fractions_at(new, sets, [0, 1], periods, block.times, rule.entry, block.motion)
        stay = (2 / slope) ** periods
        assert abs(on_set - stay) < 3 * on_set_err and on_set_err < 0.5 * stay  # resolved, not a vacuous bar
        assert abs(f[0] - cut_share * (1 - stay)) < 3 * err[0]
        assert f[0] + f[1] + on_set == pytest.approx(1.0)


def test_a_persistent_set_keeps_its_chaos_and_its_stopped_cells_share_it():
    """A chaotic attractor: nothing escapes. The followed cells run to the budget and stand;
    the stopped ones share their verdict (chaotic) and postprocessing keeps them on it. They
    stop at 448: judged at 320 (onset 256, horizon 36.04 / 0.28 = 129 periods), they are looked
    at again once onset + horizon = 385 has passed, in whole records (320 + 2 x 64)."""
    cells = 400
    motion = np.full(cells, K.M_CHAOTIC, dtype=np.int8)
    reason = np.zeros(cells, dtype=np.int8)
    period = np.zeros(cells, dtype=np.int64)
    times = np.full(cells, 320, dtype=np.int64)
    rng = np.random.default_rng(2)
    x = rng.uniform(0.0, 1.0, (cells, RECORD))

    def advance(rows, now, target):
        times[rows] = target
        x[rows] = rng.uniform(0.0, 1.0, (len(rows), RECORD))

    rule = FateRule(lyapunov=np.full(cells, 0.3), lyapunov_err=np.full(cells, 0.01), x=x, v=x, period_length=1.0,
                    record=RECORD, share=0.05)
    settle_verdicts(motion, reason, period, times, 3000, 256.0, advance, rule)
    assert (motion == K.M_CHAOTIC).all()
    followed = rule.fate == Fate.FOLLOWED
    assert 10 <= followed.sum() <= 30 and (times[followed] == 3000).all() and (times[~followed] == 448).all()
    labels = np.zeros(cells, dtype=np.int32)  # one chaotic attractor, label 0
    new, exit_label, sets = resolve_fates(labels, rule.fate, rule.boxes, motion)
    assert np.array_equal(new, labels) and sets[0].attractor == 0 and (exit_label == -1).all()
    f, err = asymptotic_fractions(new, sets, [0])
    assert f[0] == 1.0


def test_persistent_chaos_of_table_1_stays_chaotic_when_most_cells_stop():
    """Table 1, omega 2.7, eps 0.06 (Fig. 11d's chaotic window) from 8 initial values with 2
    followed: the followed cells stand chaotic at the budget; the others stop at their horizon
    (lambda T ~ 0.3: ~120 periods) and are chaotic by their set's verdict."""
    p = pgtcore.Params(omega=2.7, eps1=0.06, eps2=0.06)
    y0 = pgtcore.initial_states(p, np.linspace(0.9, 1.2, 8), np.linspace(-0.05, 0.05, 8))
    r = pgtcore.evaluate(p, y0, parallel=False, transient_budget=2000, fate_samples=2)
    assert (r.motion == pgtcore.Motion.CHAOTIC).all()
    followed = r.fate == Fate.FOLLOWED
    assert 1 <= followed.sum() <= 3 and (r.fate[~followed] == Fate.STOPPED).all()
    assert (r.transient_periods[followed] == 2000).all() and (r.transient_periods[~followed] < 2000).all()
    lam_t = r.lyapunov * 2 * np.pi / 2.7
    assert (r.horizon[~followed] <= PRECISION_EFOLDS / (lam_t[~followed] - 2 * r.lyapunov_err[~followed]
                                                          * 2 * np.pi / 2.7) + 1e-9).all()


def test_the_torus_past_the_neimark_sacker_point_is_quasi_periodic_with_its_rotation_number():
    """Table 1, omega 2.7, eps 0.035, just past the P1 branch's Neimark-Sacker point (~0.0357
    by continuation): the cells circle the unstable P1 on a thin, bent invariant curve that the
    kernel's angle test about the centroid cannot order. The curve test in the plane of the
    state's principal components calls it quasi-periodic, and its rotation number is the one
    the bifurcation predicts: near a Neimark-Sacker point the map on the torus rotates by
    arg(mu) / 2 pi of the critical multiplier pair mu of the orbit it grew from (to first order
    in the distance from the point; here within 0.02)."""
    p = pgtcore.Params(omega=2.7, eps1=0.035, eps2=0.035)
    y0 = pgtcore.initial_states(p, np.array([0.0, 1.0]), np.array([0.0, 0.1]))
    r = pgtcore.evaluate(p, y0, parallel=False)
    assert (r.motion == pgtcore.Motion.QUASIPERIODIC).all()
    rho = r.rotation
    assert np.isfinite(rho).all() and abs(rho[0] - rho[1]) < 1e-2
    centre = r.final_state[0].reshape(4, -1).mean(axis=1).repeat(3)  # near the P1 orbit inside the curve
    orbit = pgtcore.shoot(p, centre[None, :], 1)
    assert orbit.converged and orbit.spectral_radius > 1.0  # unstable: the torus is what attracts
    pair = orbit.multipliers[np.argmax(np.abs(orbit.multipliers))]
    assert abs(pair.imag) > 0  # a complex pair left the unit circle: Neimark-Sacker
    turn = abs(np.angle(pair)) / (2 * np.pi)  # in [0, 1/2], as the rotation number is folded
    assert abs(rho[0] - turn) < 0.02


def test_a_cell_circling_the_unstable_orbit_is_decided_on_the_torus_before_its_budget(monkeypatch):
    """The same torus from cells that shooting kept finding the unstable P1 inside it for
    (Reason.UNSTABLE_ONLY): before the torus look they ran to the 5,000-period budget and only
    then met the curve test (measured: 5,064 periods each, 46 of a 16 x 16 grid). Now the kernel
    ends them at the first recurrent probe and the same test decides them there: quasi-periodic
    with the torus's rotation number well before the budget, the test's 512 periods counted in
    their work. With the test refusing every curve, they go on to the budget as before: an
    early look costs time, never a verdict.

    When each cell is decided is not a property of the cell: it wanders on a chaotic transient
    before it settles on the torus (judged at 512-640 periods, its record's exponent was
    clearly positive: horizons 115-148 periods; the exponent of its last record, on the torus,
    is ~0.01 +- 0.05 per period), so it is followed past its horizon and meets the look at a
    period that depends on rounding. The two cells below took
    < 2,000 periods on the AVX2 host and 1,344 and 5,064 on an AVX-512 (Zen 5) host; an 8 x 8
    grid of (-3, 3)^2 on the latter: all 64 quasi-periodic, 61 decided before the budget,
    median 1,600; with the CPU-independent tables (pgtcore/portable.py, other last bits): 61
    quasi-periodic and 3 still followed at the budget (undetermined, Reason.TRANSIENT: an
    honest answer, no other class), 54 decided before the budget, median 1,664. So the claims
    are the grid's: no cell in another class, at least 85 % quasi-periodic and 75 % decided
    before the budget (two samples: 95-100 % and 84-95 %; as binomial samples of 64 the
    thresholds are 3.9 and 2.1 SD below the lower ones), against 0 % before the budget without
    the look."""
    p = pgtcore.Params(omega=2.7, eps1=0.035, eps2=0.035)
    g = np.linspace(-3, 3, 8)
    xs, vs = np.meshgrid(g, g, indexing="ij")
    r = pgtcore.evaluate(p, pgtcore.initial_states(p, xs.ravel(), vs.ravel()), parallel=False)
    quasi = r.motion == pgtcore.Motion.QUASIPERIODIC
    assert (quasi | ((r.motion == pgtcore.Motion.UNDETERMINED) & (r.reason == pgtcore.Reason.TRANSIENT))).all()
    assert quasi.mean() >= 0.85  # 64 and 61 of 64 seen
    assert (r.transient_periods < 5000).mean() >= 0.75  # 61 and 54 of 64 seen; the look disabled: 0 of them
    on_torus = pgtcore.evaluate(p, pgtcore.initial_states(p, np.array([0.0]), np.array([0.1])), parallel=False)
    assert np.abs(r.rotation[quasi] - on_torus.rotation[0]).max() < 1e-2
    assert (r.work[quasi] >= r.transient_periods[quasi] + 512).all()
    y0 = pgtcore.initial_states(p, np.array([-3.0, -2.2]), np.array([-1.4, -2.6]))

    refused = torus.CurveEvidence(disorder=1.0, radius_drift=1.0, rotation=math.nan)
    monkeypatch.setattr(torus, "invariant_curve_evidence", lambda record: refused)
    late = pgtcore.evaluate(p, y0, parallel=False)
    assert (late.motion == pgtcore.Motion.UNDETERMINED).all() and (late.reason == pgtcore.Reason.UNSTABLE_ONLY).all()
    assert (late.transient_periods >= 5000).all()


@pytest.mark.parametrize("odd_one,is_attractor", [
    ((K.M_UNDETERMINED, pgtcore.Reason.INCONCLUSIVE), True),  # an exponent near zero for a while: no leak
    ((K.M_UNDETERMINED, pgtcore.Reason.UNSTABLE_ONLY), True),
    ((K.M_UNDETERMINED, pgtcore.Reason.TRANSIENT), False),  # chaotic while the others kept escaping
    ((K.M_PERIODIC, pgtcore.Reason.NONE), False),  # captured: the set leaks
    ((K.M_QUASIPERIODIC, pgtcore.Reason.NONE), False),  # on a torus (Table 1, eps 0.035): the set leaks
])
def test_one_followed_cell_left_undetermined_does_not_unmake_an_attractor(odd_one, is_attractor):
    """Sect. 4.2's chaotic attractor at omega 3.5 had 63 of 64 followed cells stand chaotic and
    one end INCONCLUSIVE (its record's exponent near zero): that cell did not leave the set, so
    the set is still the attractor, in the blocks' verdict (FateRule.finish) and in the
    labelling's (resolve_fates); a captured cell or a TRANSIENT one is a leak."""
    cells, followed = 40, np.arange(0, 40, 5)
    rule = FateRule(lyapunov=np.full(cells, 0.3), lyapunov_err=np.full(cells, 0.01), x=np.zeros((cells, 4)),
                    v=np.zeros((cells, 4)), period_length=1.0, record=RECORD, share=0.2)
    rule.start(cells)
    rule.fate[:] = Fate.STOPPED
    rule.fate[followed] = Fate.FOLLOWED
    rule.boxes[:] = [0.0, 1.0, 0.0, 1.0]  # one set
    motion = np.full(cells, K.M_CHAOTIC, dtype=np.int8)
    reason = np.zeros(cells, dtype=np.int8)
    period = np.zeros(cells, dtype=np.int64)
    motion[followed[0]], reason[followed[0]] = odd_one
    rule.finish(motion, reason, period)
    stopped = rule.fate == Fate.STOPPED
    if is_attractor:
        assert (motion[stopped] == K.M_CHAOTIC).all()
    else:
        assert (motion[stopped] == K.M_UNDETERMINED).all() and (reason[stopped] == pgtcore.Reason.PAST_HORIZON).all()
    # the other samples: still chaotic, unless the leak was onto a torus, which the staged rule
    # cannot count as an escape (then they are transients the budget did not see end)
    others = followed[1:]
    if odd_one[0] == K.M_QUASIPERIODIC:
        assert (motion[others] == K.M_UNDETERMINED).all() and (reason[others] == pgtcore.Reason.TRANSIENT).all()
    else:
        assert (motion[others] == K.M_CHAOTIC).all()
    # the labelling: the chaotic attractor is label 0, the odd cell its own (undetermined or P1, label 1)
    labels = np.where(motion == K.M_CHAOTIC, 0, np.where(np.isin(motion, (K.M_PERIODIC, K.M_QUASIPERIODIC)), 1,
                                                          UNDETERMINED_LABEL))
    new, _, sets = resolve_fates(labels, rule.fate, rule.boxes, motion, reason=reason)
    assert len(sets) == 1 and (sets[0].attractor == 0) == is_attractor
    assert ((new[stopped] == 0).all() if is_attractor else (new[stopped] == TRANSIENT_LABEL).all())
