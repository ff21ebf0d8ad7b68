"""Escape statistics of chaotic transients: survival curves, escape rates and the test that
tells a chaotic set still leaking cells from one that has stopped.

A cell "escapes" when it leaves the chaotic set it wandered on: it is captured by a
periodic orbit (or diverges). For a chaotic saddle the survival probability decays
exponentially, P(t) ~ exp(-kappa t) after an initial relaxation (Lai and Tel, "Transient
Chaos", 2011, ch. 1-2). Escape times are known to whole periods (iterations of a map), so
the model is discrete: each period a surviving cell escapes with probability p, and
kappa = -ln(1 - p) per period. With d escapes over E cell-periods at risk (right-censored
cells count until they were last seen, cells that escaped before `start` not at all), the
maximum-likelihood estimate is p = d / E (geometric lifetimes), and by the delta method
se(kappa) = p / sqrt(d (1 - p)). Without an escape, kappa < -ln(0.05) / E at 95 %.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import _kernel as K
from .vocabulary import Fate, Reason

# -ln(0.05): the 95 % upper bound of a Poisson rate after zero events per unit exposure
ZERO_ESCAPE_BOUND = -math.log(0.05)
# significance of the plateau test (a survival curve that stopped decaying)
PLATEAU_LEVEL = 0.05
# ln(1 / eps_machine) = 52 ln 2: e-folds that grow a double's rounding (2^-52 relative) to the
# size of the state itself; a trajectory that has spent this many e-folds on a chaotic set no
# longer depends on its initial value at double precision (Hammel, Yorke and Grebogi 1988)
PRECISION_EFOLDS = -math.log(float(np.finfo(np.float64).eps))
# the exponent a horizon is taken from: the record's estimate less this many standard errors
# (a lower bound on lambda, so a longer horizon: a cell is called unpredictable later, never sooner)
HORIZON_SIGMAS = 2.0
# two cells' records lie on one chaotic set when their boxes in the section overlap by at least
# this share of the smaller box (cells sampling one natural measure give nearly the same box)
SET_OVERLAP = 0.25
# a stage's record contracting faster than this per period (the kernel's chaos_tol) is approaching
# an attractor: an unstable-only cell with such a record goes on (one sitting on an invariant set
# has its tangent growing instead)
CONTRACTING_T = 0.01
# the golden ratio's fractional part: i * GOLDEN mod 1 spreads the followed cells evenly over a
# block's cells, whatever their number (a low-discrepancy, deterministic choice)
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class EscapeRate:
    """An escape rate from a set of cells: per period (per iteration of a map)."""

    kappa: float  # maximum-likelihood escape rate, NaN if no cell was at risk
    err: float  # its standard error (NaN without an escape)
    bound: float  # 95 % upper bound when no cell escaped (NaN otherwise)
    escapes: int  # cells that escaped after `start`
    exposure: float  # cell-periods at risk after `start`
    at_risk: int  # cells not escaped by `start`
    start: float  # time the count starts at (the relaxation onto the set is left out)

    @property
    def lifetime(self) -> float:
        """Mean lifetime 1 / kappa on the set (inf without escapes)."""
        return 1.0 / self.kappa if self.kappa > 0 else math.inf


def _as_arrays(times: np.ndarray, escaped: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(times, dtype=float).ravel()
    e = np.asarray(escaped, dtype=bool).ravel()
    if t.shape != e.shape:
        raise ValueError(f"escaped: shape {e.shape} differs from times {t.shape}")
    keep = np.isfinite(t)
    return t[keep], e[keep]


def exposure_between(times: np.ndarray, start: float, lo: float, hi: float) -> float:
    """Cell-periods spent at risk in (lo, hi] by cells last seen (or escaped) at `times`,
    counting from `start` on."""
    t = np.asarray(times, dtype=float)
    a = max(lo, start)
    return float(np.clip(np.minimum(t, hi) - a, 0.0, None).sum()) if hi > a else 0.0


def escape_rate(times: np.ndarray, escaped: np.ndarray, start: float = 0.0) -> EscapeRate:
    """Escape rate of cells with escape (or censoring) times `times`; `escaped` says which
    left the set at that time (the others were still on it when last seen)."""
    t, e = _as_arrays(times, escaped)
    risk = t > start
    exposure = exposure_between(t[risk], start, start, math.inf)
    d = int((e & risk).sum())
    at_risk = int(risk.sum())
    if exposure <= 0:
        return EscapeRate(math.nan, math.nan, math.nan, d, exposure, at_risk, float(start))
    if d == 0:
        return EscapeRate(0.0, math.nan, ZERO_ESCAPE_BOUND / exposure, 0, exposure, at_risk, float(start))
    p = min(d / exposure, 1.0)
    if p >= 1.0:  # every cell escaped in its first period at risk
        return EscapeRate(math.inf, math.nan, math.nan, d, exposure, at_risk, float(start))
    return EscapeRate(-math.log1p(-p), p / math.sqrt(d * (1.0 - p)), math.nan, d, exposure, at_risk, float(start))


def survival_curve(times: np.ndarray, escaped: np.ndarray, at: np.ndarray, start: float = 0.0) -> np.ndarray:
    """Kaplan-Meier survival S(t) at the times `at`, over the cells not escaped by `start`
    (S(start) = 1); NaN where no cell is left under observation."""
    t, e = _as_arrays(times, escaped)
    risk = t > start
    t, e = t[risk], e[risk]
    at = np.asarray(at, dtype=float)
    out = np.full(at.shape, np.nan)
    if not t.size:
        return out
    event_times = np.unique(t[e])
    factors = np.ones(event_times.size)
    for i, u in enumerate(event_times):
        n_risk = int((t >= u).sum())
        factors[i] = 1.0 - int(((t == u) & e).sum()) / n_risk
    cumulative = np.cumprod(factors)
    last_seen = t.max()
    for i, x in enumerate(at.ravel()):
        if x < start or x > last_seen:
            continue
        j = np.searchsorted(event_times, x, side="right")
        out.flat[i] = cumulative[j - 1] if j > 0 else 1.0
    return out


def escapes_stopped(times: np.ndarray, escaped: np.ndarray, now: float, start: float = 0.0,
                    level: float = PLATEAU_LEVEL) -> bool:
    """True when the set's escapes have stopped: none in the last stage (now / 2, now],
    a stage as long as all the time before it, while d >= 1 escapes in (start, now / 2]
    make a stage without any unlikely at the earlier rate. Under one constant rate the d
    escapes fall into the two stages in proportion to their exposures, so all d fall into
    the earlier one with probability (E_early / (E_early + E_late))^d (exact, conditional
    on d); the plateau is significant when that is below `level`. A set that never
    escaped gives no evidence either way (False): a long transient and an attractor look
    the same until the budget."""
    t, e = _as_arrays(times, escaped)
    seen = np.minimum(t, now)
    half = max(start, 0.5 * now)
    late = e & (t > half) & (t <= now)
    if late.any():
        return False
    early = e & (t > start) & (t <= half)
    d = int(early.sum())
    if d == 0:
        return False
    e_early = exposure_between(seen, start, start, half)
    e_late = exposure_between(seen, start, half, now)
    if e_late <= 0:
        return False
    return (e_early / (e_early + e_late)) ** d < level


def escaped_cells(motion: np.ndarray) -> np.ndarray:
    """Cells that left the chaotic set: captured by a periodic orbit, or diverged. Every other
    computed cell was still uncaptured when last seen (a censored lifetime)."""
    motion = np.asarray(motion)
    return (motion == K.M_PERIODIC) | (motion == K.M_UNBOUNDED)


def cells_escape_rate(motion: np.ndarray, times: np.ndarray, start: float) -> EscapeRate:
    """The escape rate of the cells of one parameter value (motion codes < 0, not computed,
    left out): capture times of the escaped cells, last-seen times of the others."""
    motion = np.asarray(motion).ravel()
    computed = motion >= 0
    return escape_rate(np.asarray(times).ravel()[computed], escaped_cells(motion[computed]), start)


def horizon_periods(lam_T: np.ndarray, err_T: np.ndarray) -> np.ndarray:
    """The predictability horizon in periods, ln(1 / eps_machine) / lambda_lo, of cells whose
    record has the exponent `lam_T` per period with standard error `err_T`: lambda_lo is the
    estimate less HORIZON_SIGMAS standard errors; inf where lambda_lo <= 0 (no horizon)."""
    err = np.asarray(err_T, dtype=float)
    lam = np.asarray(lam_T, dtype=float) - HORIZON_SIGMAS * np.where(np.isnan(err), np.inf, err)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.isfinite(lam) & (lam > 0), PRECISION_EFOLDS / np.where(lam > 0, lam, 1.0), np.inf)


def record_boxes(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(cells, 4) boxes [x_min, x_max, v_min, v_max] of records (cells, points) in a section."""
    x, v = np.asarray(x, dtype=float), np.asarray(v, dtype=float)
    return np.stack([x.min(axis=1), x.max(axis=1), v.min(axis=1), v.max(axis=1)], axis=1)


def chaotic_sets(boxes: np.ndarray, overlap: float = SET_OVERLAP) -> np.ndarray:
    """Which chaotic set each record lies on: records whose boxes (record_boxes) overlap by at
    least `overlap` of the smaller box are on one set (and so, transitively, are their
    partners). Returns set ids 0, 1, ... in the order of each set's first record. A box of
    zero width in one coordinate counts that coordinate as overlapping when the intervals
    touch. Separated sets are told apart; sets whose boxes interleave are not (docs/model.md)."""
    b = np.asarray(boxes, dtype=float).reshape(-1, 4)
    count = len(b)
    parent = np.arange(count)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def share(lo1: np.ndarray, hi1: np.ndarray, lo2: float, hi2: float) -> np.ndarray:
        inter = np.clip(np.minimum(hi1, hi2) - np.maximum(lo1, lo2), 0.0, None)
        width = np.minimum(hi1 - lo1, hi2 - lo2)
        touch = np.minimum(hi1, hi2) >= np.maximum(lo1, lo2)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(width > 0, inter / np.where(width > 0, width, 1.0), touch.astype(float))

    for i in range(count):
        if not np.isfinite(b[i]).all():
            continue
        j = np.arange(i + 1, count)
        together = (share(b[j, 0], b[j, 1], b[i, 0], b[i, 1]) * share(b[j, 2], b[j, 3], b[i, 2], b[i, 3])
                    >= overlap) & np.isfinite(b[j]).all(axis=1)
        for k in j[together]:
            ri, rk = root(i), root(int(k))
            if ri != rk:
                parent[max(ri, rk)] = min(ri, rk)
    roots = np.array([root(i) for i in range(count)], dtype=np.int64)
    _, ids = np.unique(roots, return_inverse=True)
    return ids.astype(np.int64)


def follow_mask(indices: np.ndarray, share: float) -> np.ndarray:
    """Which of the cells `indices` (positions in their batch) are followed when a share
    `share` of a set's unpredictable cells is: frac((i + 1) GOLDEN) < share, an even,
    deterministic spread over the batch that a resume reproduces."""
    i = np.asarray(indices, dtype=float)
    return np.mod((i + 1.0) * GOLDEN, 1.0) < share


@dataclass
class FateRule:
    """What settle_verdicts needs to stop following cells past their predictability horizon.

    The arrays are the batch's (cells,) and are read as the stages update them: `lyapunov`
    and `lyapunov_err` per unit time over each cell's last record, `x` and `v` its record's
    points in the section (cells, points). `share` of each chaotic set's unpredictable cells
    is followed on (at least one per set); the others stop. Filled in: `fate`
    (vocabulary.Fate), `horizon` (periods: the one the cell was judged by, frozen then),
    `onset` (start of the first chaotic record, -1 if none), `entry` (the period at which it
    was judged past its horizon: where a stopped cell stops and a followed cell's time at risk
    of escape starts, -1 if never) and `boxes` (the record's box when it passed its horizon)."""

    lyapunov: np.ndarray
    lyapunov_err: np.ndarray
    x: np.ndarray
    v: np.ndarray
    period_length: float  # T, so that lambda T is the exponent per period
    record: int  # periods of a record (the chaotic record starts this long before its end)
    share: float
    fate: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    horizon: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    onset: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    entry: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    boxes: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 4)))

    def start(self, cells: int) -> None:
        self.fate = np.zeros(cells, dtype=np.int8)
        self.horizon = np.full(cells, np.nan)
        self.onset = np.full(cells, -1, dtype=np.int64)
        self.entry = np.full(cells, -1, dtype=np.int64)
        self.boxes = np.full((cells, 4), np.nan)

    def sort(self, chaotic: np.ndarray, times: np.ndarray, now: int) -> np.ndarray:
        """At a stage `now` of the provisional chaotic cells `chaotic` (batch positions): note
        their onsets and horizons, and decide for those newly past their horizon which are
        followed. Returns the cells that stop here."""
        first = chaotic[self.onset[chaotic] < 0]
        self.onset[first] = np.maximum(times[first] - self.record, 0)
        # a sorted cell keeps the horizon it was judged by (its later records would only move
        # the number, not the verdict)
        chaotic = chaotic[self.fate[chaotic] == Fate.PREDICTABLE]
        h = horizon_periods(self.lyapunov[chaotic] * self.period_length,
                            self.lyapunov_err[chaotic] * self.period_length)
        self.horizon[chaotic] = h
        past = chaotic[now - self.onset[chaotic] >= h]
        if not past.size:
            return past
        self.entry[past] = now
        self.boxes[past] = record_boxes(self.x[past], self.v[past])
        sorted_ = np.flatnonzero(self.fate != Fate.PREDICTABLE)
        pool = np.concatenate([sorted_, past])
        ids = chaotic_sets(self.boxes[pool])
        new_ids = ids[len(sorted_):]
        for s in np.unique(new_ids):
            members = past[new_ids == s]
            chosen = follow_mask(members, self.share)
            already = (self.fate[sorted_[ids[:len(sorted_)] == s]] == Fate.FOLLOWED).any()
            if not chosen.any() and not already:
                chosen[0] = True  # every set has a sample to tell where it leads
            self.fate[members[chosen]] = Fate.FOLLOWED
            self.fate[members[~chosen]] = Fate.STOPPED
        return past[self.fate[past] == Fate.STOPPED]

    def next_look(self, rows: np.ndarray, now: int) -> np.ndarray:
        """When each of `rows` should be judged next for its horizon: at onset + horizon,
        rounded up to whole records after `now` (at least one: the stage ends with a record; and
        few distinct times, so that the cells of a stage still fill the lockstep kernel's lanes
        together); never for cells without a horizon or already sorted (int64 max: the stage's
        own end applies)."""
        later = np.full(len(rows), np.iinfo(np.int64).max, dtype=np.int64)
        open_ = (self.fate[rows] == Fate.PREDICTABLE) & (self.onset[rows] >= 0) & np.isfinite(self.horizon[rows])
        wait = self.onset[rows[open_]] + self.horizon[rows[open_]] - now
        later[open_] = now + self.record * np.maximum(1, np.ceil(wait / self.record)).astype(np.int64)
        return later

    def finish(self, motion: np.ndarray, reason: np.ndarray, period: np.ndarray) -> None:
        """The stopped cells' verdict once every followed cell is decided: a set whose
        followed cells stood as chaotic, none leaving it (`left_the_set`), is an attractor as
        far as the budget shows, and its stopped cells share that verdict;
        a set any of whose followed cells escaped, or stayed a transient at the budget, is a
        transient chaotic set, and its stopped cells are UNDETERMINED with
        Reason.PAST_HORIZON: their fate is the set's exit distribution; where some of its
        followed cells landed on a torus, those still chaotic at the end are UNDETERMINED with
        Reason.TRANSIENT."""
        sorted_ = np.flatnonzero(self.fate != Fate.PREDICTABLE)
        if not sorted_.size:
            return
        ids = chaotic_sets(self.boxes[sorted_])
        for s in np.unique(ids):
            members = sorted_[ids == s]
            followed = members[self.fate[members] == Fate.FOLLOWED]
            stopped = members[self.fate[members] == Fate.STOPPED]
            stood = motion[followed] == K.M_CHAOTIC
            if stood.any() and not left_the_set(motion[followed], reason[followed]).any():
                continue
            motion[stopped] = K.M_UNDETERMINED
            reason[stopped] = Reason.PAST_HORIZON
            period[stopped] = 0
            if (motion[followed] == K.M_QUASIPERIODIC).any():
                # exits onto a torus, which the staged rule does not count as escapes (they are
                # decided after it): its confirmation of the samples still chaotic at the budget
                # rested on no escape being seen, so they are chaotic transients the budget did
                # not see end (Reason.TRANSIENT, as the staged rule says where exits are captures)
                on_it = followed[stood]
                motion[on_it], reason[on_it], period[on_it] = K.M_UNDETERMINED, Reason.TRANSIENT, 0


def left_the_set(motion: np.ndarray, reason: np.ndarray) -> np.ndarray:
    """Which followed cells are evidence that their chaotic set leaks: captured by a periodic
    orbit or by a torus (quasi-periodic: a record that keeps the cyclic order of a closed curve
    is no longer on a set with a positive exponent; Table 1, eps 0.035, where the saddle's
    cells settle on the torus), diverged, contracting onto something, or still chaotic while
    other cells of the value kept escaping (Reason.TRANSIENT). A followed cell undetermined for another reason
    (an exponent near zero for a while, only unstable orbits near it, the budget before
    probe_start) did not leave: on a chaotic attractor a finite record's exponent dips near
    zero now and then (Sect. 4.2, omega 3.5 and 3.65: 1 and 3 of 64 followed cells), and
    counting such a cell as a leak made the whole attractor a transient."""
    motion, reason = np.asarray(motion), np.asarray(reason)
    undetermined = motion == K.M_UNDETERMINED
    return (motion == K.M_PERIODIC) | (motion == K.M_QUASIPERIODIC) | (motion == K.M_UNBOUNDED) | (
        undetermined & ((reason == Reason.TRANSIENT) | (reason == Reason.CONTRACTING)))


def settle_verdicts(motion: np.ndarray, reason: np.ndarray, period: np.ndarray, times: np.ndarray, budget: int,
                    start: float, advance: Callable[[np.ndarray, int, int], None],
                    fates: FateRule | None = None) -> None:
    """The staged chaos verdict (pgtcore.settle_batch) on a batch's arrays, in place.

    With `fates`, a provisional chaotic cell past its predictability horizon (FateRule.sort)
    is either followed on as its set's sample or stops where it is: following it further
    would only add one draw of where the set's escapes lead. Stopped cells are censored at
    their stop (the choice does not depend on their future, so the escape statistics stay
    unbiased) and get their verdict from their set's followed cells (FateRule.finish).

    `times[i]` is how far cell i has been integrated (its escape time once captured);
    chaotic and quasi-periodic cells are provisional. `advance(rows, now, target)` goes on
    integrating those rows, all at `now`, up to `target` and updates the four arrays (a
    cell captured meanwhile becomes periodic with its escape time). The earliest
    provisional cells are judged first, so every other cell of the set has been seen at
    least as far when they are."""
    confirmed = np.zeros(motion.shape, dtype=bool)
    judged = np.zeros(motion.shape, dtype=bool)  # had a provisional verdict at some stage
    parked = np.zeros(motion.shape, dtype=bool)  # stopped past the horizon, verdict at the end
    if fates is not None:
        fates.start(len(motion))

    def verdict() -> np.ndarray:
        return (motion == K.M_CHAOTIC) | (motion == K.M_QUASIPERIODIC)

    def stalled() -> np.ndarray:
        # judged once, then a stage's record was neither chaotic nor periodic (e.g. contracting
        # onto an orbit not yet captured): the cell still has budget, as it would in the kernel
        going = reason != K.R_UNSTABLE_ONLY
        if fates is not None:  # beside an unstable orbit but contracting: approaching the attractor nearby
            going |= fates.lyapunov * fates.period_length < -CONTRACTING_T
        return (judged & (motion == K.M_UNDETERMINED) & (reason != K.R_TRANSIENT) & going & (times < budget))

    while True:
        judged |= verdict()
        pending = np.flatnonzero((verdict() & ~confirmed & ~parked) | stalled())
        if not pending.size:
            if fates is not None:
                fates.finish(motion, reason, period)
            return
        now = int(times[pending].min())
        group = pending[times[pending] == now]
        chaotic = group[verdict()[group]]
        rows = group[~verdict()[group]]  # stalled: they only go on
        escaped = escaped_cells(motion)
        if chaotic.size and escapes_stopped(times, escaped, now, start):
            confirmed[chaotic] = True
        elif chaotic.size and now >= budget:
            half = max(start, 0.5 * now)
            if (escaped & (times > half) & (times <= now)).any():
                motion[chaotic] = K.M_UNDETERMINED
                reason[chaotic] = K.R_TRANSIENT
                period[chaotic] = 0
            confirmed[chaotic] = True
        else:
            rows = group
            if fates is not None and chaotic.size:
                stop = fates.sort(chaotic[motion[chaotic] == K.M_CHAOTIC], times, now)
                parked[stop] = True
                rows = rows[~parked[rows]]
        if rows.size:
            targets = np.full(len(rows), min(2 * now, budget), dtype=np.int64)
            if fates is not None:  # a cell not yet past its horizon stops at it, not a whole stage later
                targets = np.minimum(targets, fates.next_look(rows, now))
            for target in np.unique(targets):
                advance(rows[targets == target], now, int(target))
            if (times[rows] <= now).any():
                raise RuntimeError("advance: a cell did not move past its stage")
