"""Transient chaos: the escape-rate estimator against a map whose chaotic saddle has a known
escape rate, the staged chaos verdict on synthetic blocks, and the model's own cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pgtcore
from pgtcore import _kernel as K
from pgtcore.survival import escape_rate, escapes_stopped, settle_verdicts, survival_curve


def open_tent_escape_times(slope: float, cells: int, horizon: int, seed: int) -> np.ndarray:
    """Iterations until x leaves [0, 1] under x -> slope * min(x, 1 - x), from uniform x0;
    `horizon + 1` for points still inside after `horizon` iterations (censored). The
    surviving set after n iterations is 2^n intervals of length slope^-n: P(T > n) =
    (2 / slope)^n exactly, kappa = ln(slope / 2)."""
    x = np.random.default_rng(seed).uniform(0.0, 1.0, cells)
    times = np.full(cells, horizon + 1, dtype=float)
    alive = np.ones(cells, dtype=bool)
    for n in range(1, horizon + 1):
        x = np.where(alive, slope * np.minimum(x, 1.0 - x), x)
        out = alive & ((x < 0.0) | (x > 1.0))
        times[out] = n
        alive &= ~out
    return times


@pytest.mark.parametrize("slope", [2.5, 3.0, 4.0])
def test_escape_rate_of_the_open_tent_map(slope):
    """kappa = ln(s / 2) recovered within 3 of its stated standard errors, with censoring
    (horizon 12) and with the first 2 iterations left out (left truncation)."""
    times = open_tent_escape_times(slope, 20000, 12, seed=1)
    escaped = times <= 12
    censored = np.minimum(times, 12)
    exact = math.log(slope / 2.0)
    for start in (0.0, 2.0):
        r = escape_rate(censored, escaped, start=start)
        assert r.escapes > 1000
        assert abs(r.kappa - exact) < 3.0 * r.err, (start, r)
        assert r.err < 0.05 * exact  # the error is informative, not merely wide


def test_survival_curve_of_the_open_tent_map():
    """Kaplan-Meier S(n) = (2/s)^n within 4 binomial standard errors."""
    slope = 3.0
    times = open_tent_escape_times(slope, 20000, 10, seed=2)
    escaped = times <= 10
    at = np.arange(0, 9)
    s = survival_curve(np.minimum(times, 10), escaped, at)
    exact = (2.0 / slope) ** at
    se = np.sqrt(exact * (1 - exact) / 20000) + 1e-12
    assert np.all(np.abs(s - exact) <= 4 * se)


def test_no_escape_gives_a_bound():
    r = escape_rate(np.full(10, 1000.0), np.zeros(10, dtype=bool), start=200.0)
    assert r.escapes == 0 and r.kappa == 0.0
    assert r.bound == pytest.approx(-math.log(0.05) / (10 * 800.0))


def test_escapes_stopped_needs_an_earlier_rate_and_a_quiet_stage():
    rng = np.random.default_rng(3)
    saddle = rng.exponential(300.0, 200) + 256  # escape times of a leaking set
    persistent = np.full(200, 4000.0)  # still on the set when last seen
    both = np.concatenate([saddle, persistent])
    escaped = np.concatenate([np.ones(200, bool), np.zeros(200, bool)])
    # the saddle empties long before 4000: the survival curve has a plateau
    assert escapes_stopped(both, escaped, 4000, start=256)
    # a set that goes on leaking at the same rate has no plateau
    leak = rng.exponential(3000.0, 400) + 256
    assert not escapes_stopped(np.minimum(leak, 4000), leak <= 4000, 4000, start=256)
    # a set that never escaped gives no evidence either way
    assert not escapes_stopped(persistent, np.zeros(200, bool), 4000, start=256)


class SyntheticBlock:
    """Cells that wander (chaotic) until a hidden lifetime and are then captured by a
    periodic orbit: the `advance` callback of settle_verdicts, with the kernel's first
    verdict at 320 periods (probe_start 256 + a 64-period record)."""

    def __init__(self, lifetimes: np.ndarray):
        self.lifetimes = np.asarray(lifetimes, dtype=float)
        n = len(self.lifetimes)
        first = 320
        caught = self.lifetimes <= first
        self.motion = np.where(caught, K.M_PERIODIC, K.M_CHAOTIC).astype(np.int8)
        self.reason = np.zeros(n, dtype=np.int8)
        self.period = np.where(caught, 1, 0)
        self.times = np.where(caught, np.ceil(self.lifetimes), first).astype(np.int64)
        self.integrated = self.times.astype(float).copy()

    stall = False  # a stage's record may contract onto the orbit before the capture

    def advance(self, rows, now, target):
        for i in rows:
            if self.lifetimes[i] <= target:
                self.motion[i], self.period[i] = K.M_PERIODIC, 1
                self.times[i] = int(math.ceil(self.lifetimes[i]))
            else:
                self.times[i] = target
                if self.stall and target >= self.lifetimes[i] - 1000:
                    self.motion[i], self.reason[i] = K.M_UNDETERMINED, K.R_CONTRACTING
            self.integrated[i] = self.times[i]

    def settle(self, budget=5000):
        settle_verdicts(self.motion, self.reason, self.period, self.times, budget, 256.0, self.advance)
        return self


def test_a_block_that_wanders_1500_periods_then_settles_stores_no_chaos():
    """Every cell wanders ~1500 periods (1400-1600), with no escape before: the old rule
    (and any verdict at 320-640 periods) stored all of it as chaos."""
    block = SyntheticBlock(np.random.default_rng(4).uniform(1400, 1600, 256)).settle()
    assert (block.motion == K.M_PERIODIC).all()
    assert np.array_equal(block.times, np.ceil(block.lifetimes).astype(int))


def test_a_cell_whose_record_stalls_between_stages_goes_on_to_its_capture():
    """A stage's record that is neither chaotic nor periodic (contracting onto an orbit that
    the loose repeat has not caught yet) leaves the cell's budget to run: it is captured
    later, never left undetermined at 640 periods."""
    block = SyntheticBlock(np.random.default_rng(7).uniform(1200, 2400, 64))
    block.stall = True
    block.settle()
    assert (block.motion == K.M_PERIODIC).all()
    assert np.array_equal(block.times, np.ceil(block.lifetimes).astype(int))


def test_a_leaking_saddle_is_transient_never_chaotic():
    """Exponential lifetimes with mean 1500 (kappa = 6.7e-4 per period): the ~9 of 256
    cells still wandering at the 5000-period budget are TRANSIENT, and the estimated rate
    matches."""
    lifetimes = 256 + np.random.default_rng(5).exponential(1500.0, 256)
    block = SyntheticBlock(lifetimes).settle()
    assert not (block.motion == K.M_CHAOTIC).any()
    left = block.motion == K.M_UNDETERMINED
    assert left.sum() == (lifetimes > 5000).sum() > 0
    assert (block.reason[left] == K.R_TRANSIENT).all()
    r = escape_rate(block.times, block.motion == K.M_PERIODIC, start=256)
    assert abs(r.kappa - 1 / 1500) < 3 * r.err


def test_an_attractor_beside_a_saddle_is_confirmed_before_the_budget():
    """Half the cells on a saddle (mean lifetime 100 periods, the last escape near 800),
    half on a persistent chaotic attractor: the plateau confirms the attractor's cells at
    the first stage whose second half is quiet (2560 periods, not the 5000 budget), and no
    saddle cell is left chaotic."""
    rng = np.random.default_rng(6)
    lifetimes = np.concatenate([256 + rng.exponential(100.0, 128), np.full(128, np.inf)])
    block = SyntheticBlock(lifetimes).settle()
    chaotic = block.motion == K.M_CHAOTIC
    assert chaotic.sum() == 128 and chaotic[128:].all()
    assert lifetimes[:128].max() < 1280
    assert block.integrated[128:].max() == 2560


def test_a_persistent_set_without_escapes_runs_to_the_budget():
    block = SyntheticBlock(np.full(64, np.inf)).settle(budget=3000)
    assert (block.motion == K.M_CHAOTIC).all() and (block.times == 3000).all()


def test_persistent_chaos_of_table_1_stays_chaotic():
    """Table 1, omega 2.7, eps 0.06: the paper's chaotic window (Fig. 11d); lambda T ~ 0.3
    over the last record, no escape over the whole budget."""
    p = pgtcore.Params(omega=2.7, eps1=0.06, eps2=0.06)
    y0 = pgtcore.initial_states(p, np.array([0.9, 1.05, 1.2]), np.array([0.0, 0.05, -0.05]))
    r = pgtcore.evaluate(p, y0, parallel=False, transient_budget=2000)
    assert (r.motion == pgtcore.Motion.CHAOTIC).all()
    assert (r.transient_periods == 2000).all()
    lam_t = r.lyapunov * 2 * np.pi / 2.7
    assert (lam_t > 0.2).all() and (r.lyapunov > 3 * r.lyapunov_err).all()


def test_sect_4_2_transients_are_not_stored_as_chaos():
    """omega 4.08, eps 0.14, F 0.1 on a 5 x 5 grid of (-3, 3)^2: most cells wander for
    hundreds to thousands of periods. Against brute force (5000 periods, early stop at a
    1e-8 repeat, a 256-period record): every cell brute force finds periodic is periodic
    with the same period here or undetermined, and nothing is stored as chaos while the
    set still escapes."""
    p = pgtcore.Params(omega=4.08, eps1=0.14, eps2=0.14, F1=0.1, F2=0.1)
    g = np.linspace(-3, 3, 5)
    xs, vs = np.meshgrid(g, g, indexing="ij")
    y0 = pgtcore.initial_states(p, xs.ravel(), vs.ravel())
    r = pgtcore.evaluate(p, y0, parallel=False)
    brute = pgtcore.evaluate(p, y0, method="fixed", n_transient=5000, early_stop=True, n_record=256)
    periodic = brute.motion == pgtcore.Motion.PERIODIC
    # enough captured cells for the comparison below to mean something (90 % of them the same).
    # How many escape within 5,000 periods is a sample of the escape process,
    # not a property of the cells: 19 of 25 on the AVX2 host, 12 of 25 on an AVX-512 (Zen 5) host
    assert periodic.sum() >= 6  # a binomial count over 25 cells: 6 is 2.4 SD below the 12 seen, 5 SD below the 19
    same = (r.motion == brute.motion) & (r.period == brute.period)
    assert (same | (r.motion == pgtcore.Motion.UNDETERMINED))[periodic].all()
    assert same[periodic].mean() >= 0.9
    assert not (r.motion == pgtcore.Motion.CHAOTIC).any()
    left = r.motion == pgtcore.Motion.UNDETERMINED
    assert (r.reason[left & (r.transient_periods >= 5000)] != pgtcore.Reason.NONE).all()
