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

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import _kernel as K

# -ln(0.05): the 95 % upper bound of a Poisson rate after zero events per unit exposure
ZERO_ESCAPE_BOUND = -math.log(0.05)
# significance of the plateau test (a survival curve that stopped decaying)
PLATEAU_LEVEL = 0.05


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


def settle_verdicts(motion: np.ndarray, reason: np.ndarray, period: np.ndarray, times: np.ndarray, budget: int,
                    start: float, advance: Callable[[np.ndarray, int, int], None]) -> None:
    """The staged chaos verdict (pgtcore.settle_batch) on a batch's arrays, in place.

    `times[i]` is how far cell i has been integrated (its escape time once captured);
    chaotic and quasi-periodic cells are provisional. `advance(rows, now, target)` goes on
    integrating those rows, all at `now`, up to `target` and updates the four arrays (a
    cell captured meanwhile becomes periodic with its escape time). The earliest
    provisional cells are judged first, so every other cell of the set has been seen at
    least as far when they are."""
    confirmed = np.zeros(motion.shape, dtype=bool)
    judged = np.zeros(motion.shape, dtype=bool)  # had a provisional verdict at some stage

    def verdict() -> np.ndarray:
        return (motion == K.M_CHAOTIC) | (motion == K.M_QUASIPERIODIC)

    def stalled() -> np.ndarray:
        # judged once, then a stage's record was neither chaotic nor periodic (e.g. contracting
        # onto an orbit not yet captured): the cell still has budget, as it would in the kernel
        return (judged & (motion == K.M_UNDETERMINED) & (reason != K.R_TRANSIENT)
                & (reason != K.R_UNSTABLE_ONLY) & (times < budget))

    while True:
        judged |= verdict()
        pending = np.flatnonzero((verdict() & ~confirmed) | stalled())
        if not pending.size:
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
        if rows.size:
            advance(rows, now, min(2 * now, budget))
            if (times[rows] <= now).any():
                raise RuntimeError("advance: a cell did not move past its stage")
