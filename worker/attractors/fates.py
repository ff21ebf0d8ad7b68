"""Fates of the cells past their predictability horizon: the chaotic sets of one scan value,
where their escapes lead (exit distributions), and the basin fractions as t -> infinity.

A cell that has wandered on a chaotic set for longer than its predictability horizon
(pgtcore.horizon_periods) has no individual fate at double precision: where it lands is one
draw of the set's exit distribution. The blocks follow a share of such cells on to their
escape (vocabulary.Fate.FOLLOWED) and stop the rest (STOPPED). Here, per scan value:

* the past-horizon cells are grouped into chaotic sets by where their records lie in the
  section (pgtcore.chaotic_sets on the stored `chaos_box`, across all blocks of the value);
* a set's exit distribution is counted on its followed cells: the attractor each one was
  captured by (or unbounded); followed cells still on the set at the budget are censored and
  counted apart. Under one constant escape rate and an exit distribution that does not
  change with the time of escape (a chaotic saddle's, Lai and Tel 2011, ch. 2) the censored
  cells leave the set the same way, so they are left out of the shares, not counted as
  undetermined;
* a set whose followed cells all stayed on one chaotic attractor to the budget is that
  attractor: its cells keep the attractor's label. Every other past-horizon cell is labelled
  TRANSIENT_LABEL (a chaotic transient) and its fate is its set's distribution; a set with
  no escape seen (all followed cells censored) leaves its cells' fate undetermined;
* fraction_A (t -> infinity) = (n_A + sum_s n_s p_sA) / N, n_A the predictable cells on A,
  n_s the set's cells, p_sA = c_sA / m_s its exit share over its m_s escapes; variance
  f (1 - f) / N (the initial values, binomial as for any basin fraction) plus
  sum_s (n_s / N)^2 p_sA (1 - p_sA) / m_s (the exit shares' sampling, independent draws).
* a set's escape rate kappa_s from its followed cells, each at risk from the period it was
  judged past its horizon (`fate_entry`) to its capture or the budget (pgtcore.escape_rate:
  right-censored, left-truncated at entry, so the time a cell had to survive to be chosen
  does not bias it);
* the fractions at a finite time T (what a brute force of T periods would find, as a
  distribution): a past-horizon cell that entered at e_i is still on its set at T with
  probability S_i = exp(-kappa_s (T - e_i)), else it went to A with p_sA; a predictable cell
  counts on its own label once captured (its capture time <= T), on the transient before.
  fraction_A(T) = (n_A(T) + sum_s p_sA sum_i (1 - S_i)) / N and the share on the sets
  g(T) = (n_late(T) + sum_s sum_i S_i) / N; variances as above plus, for kappa's error
  (delta method), (sum_i (T - e_i) S_i / N)^2 se(kappa_s)^2 times p_sA^2 (for A) or 1 (for g).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pgtcore import EscapeRate, chaotic_sets, escape_rate
from pgtcore.survival import left_the_set
from pgtcore.vocabulary import TRANSIENT_LABEL, UNDETERMINED_LABEL, Fate, Motion

# 95 % two-sided normal quantile: the Wilson interval of an exit share
Z95 = 1.959963984540054


@dataclass
class ChaoticSet:
    """One chaotic set of one scan value, with where its followed cells went."""

    scan: int
    cells: int  # past-horizon cells on it (followed and stopped)
    followed: int
    censored: int  # followed cells still on the set at the budget
    box: np.ndarray  # (4,) union of its cells' boxes in (x_s1, v_s1)
    exits: dict[int, int] = field(default_factory=dict)  # destination label -> followed cells that went there
    attractor: int | None = None  # the label of the chaotic attractor it is, if its followed cells all stood
    escape: EscapeRate | None = None  # from its followed cells, when their entry and capture times were given
    members: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # its cells (positions)

    @property
    def escapes(self) -> int:
        return int(sum(self.exits.values()))

    def share(self, label: int) -> float:
        return self.exits.get(label, 0) / self.escapes if self.escapes else math.nan


def wilson(count: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial share count / n (NaN for n = 0): it keeps its
    coverage at shares near 0 and 1, where the plain normal interval collapses to a point."""
    if n <= 0:
        return math.nan, math.nan
    p = count / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # at p = 0 or 1 an end is p itself, which rounding would leave just inside
    return max(0.0, min(centre - half, p)), min(1.0, max(centre + half, p))


def resolve_fates(labels: np.ndarray, fate: np.ndarray, boxes: np.ndarray, motion: np.ndarray, scan: int = 0,
                  times: np.ndarray | None = None, entry: np.ndarray | None = None,
                  reason: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, list[ChaoticSet]]:
    """One scan value's labels with every past-horizon cell's fate made a distribution.

    `labels` (cells,) as label_cells gives them, `fate` the stored vocabulary.Fate codes,
    `boxes` (cells, 4) the stored chaos_box, `motion` the stored motion codes; with `times`
    (the stored transient_periods: capture or last-seen) and `entry` (fate_entry) each set
    gets its escape rate; with `reason` (the stored reason codes) a followed cell left
    undetermined for a reason that is no leak (pgtcore.survival.left_the_set) does not make
    an attractor's set a transient one, as in the blocks' own verdict. Returns the new labels (TRANSIENT_LABEL for the cells of transient
    sets), `exit_label` (cells,): where each followed cell of a transient set went (-1 for
    the others), and the sets."""
    labels = np.asarray(labels).copy()
    exit_label = np.full(labels.shape, -1, dtype=np.int32)
    past = np.flatnonzero((fate == Fate.FOLLOWED) | (fate == Fate.STOPPED))
    if not past.size:
        return labels, exit_label, []
    ids = chaotic_sets(boxes[past])
    sets = []
    for s in np.unique(ids):
        members = past[ids == s]
        followed = members[fate[members] == Fate.FOLLOWED]
        went = labels[followed]
        on_set = (went == UNDETERMINED_LABEL) | (motion[followed] == Motion.UNDETERMINED)
        destinations = went[~on_set]
        box = np.array([np.nanmin(boxes[members, 0]), np.nanmax(boxes[members, 1]),
                        np.nanmin(boxes[members, 2]), np.nanmax(boxes[members, 3])])
        found = ChaoticSet(scan, len(members), len(followed), int(on_set.sum()), box,
                           {int(a): int(c) for a, c in zip(*np.unique(destinations, return_counts=True))},
                           members=members)
        standing = motion[followed] == Motion.CHAOTIC  # a torus a followed cell reached is an exit
        left = left_the_set(motion[followed], reason[followed]) if reason is not None else ~standing
        if standing.any() and not left.any() and len(np.unique(went[standing])) == 1:
            # a chaotic attractor: its cells are on it, no transient, nothing escaped
            found.attractor = int(went[standing][0])
            found.exits = {}
        else:
            exit_label[followed] = np.where(on_set, UNDETERMINED_LABEL, went)
            labels[members] = TRANSIENT_LABEL
        if times is not None and entry is not None and followed.size:
            # each followed cell's clock starts when it was chosen: time at risk after its entry
            escaped = ~on_set if found.attractor is None else np.zeros(followed.size, dtype=bool)
            found.escape = escape_rate(np.asarray(times, dtype=float)[followed] - np.asarray(entry)[followed],
                                       escaped, start=0.0)
        sets.append(found)
    return labels, exit_label, sets


def asymptotic_fractions(labels: np.ndarray, sets: list[ChaoticSet], targets: list[int]
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Fractions as t -> infinity of the destinations `targets` (attractor labels, or
    UNBOUNDED_LABEL / UNDETERMINED_LABEL) over the computed cells (`labels` >= -4 but not
    not-computed), with their standard errors (module docstring)."""
    computed = labels != -1
    n = int(computed.sum())
    f = np.full(len(targets), np.nan)
    err = np.full(len(targets), np.nan)
    if n == 0:
        return f, err
    transient_sets = [s for s in sets if s.attractor is None]
    for i, target in enumerate(targets):
        mass = float((labels == target).sum())
        var_exit = 0.0
        for s in transient_sets:
            if s.escapes:
                p = s.share(target)
                mass += s.cells * p
                var_exit += (s.cells / n) ** 2 * p * (1 - p) / s.escapes
            elif target == UNDETERMINED_LABEL:  # no escape seen: where it leads is not known
                mass += s.cells
        f[i] = mass / n
        err[i] = math.sqrt(max(f[i] * (1 - f[i]), 0.0) / n + var_exit)
    return f, err


def fractions_at(labels: np.ndarray, sets: list[ChaoticSet], targets: list[int], periods: float,
                 times: np.ndarray, entry: np.ndarray, motion: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Fractions of the destinations `targets` at `periods` (a finite time T), with their
    standard errors, and the share still on a chaotic transient at T with its error (module
    docstring). `labels` as resolve_fates returns them, `sets` with their escape rates,
    `times` the stored transient_periods, `entry` the stored fate_entry, `motion` the stored
    motion codes (a periodic cell's time is its capture time). A set without an
    escape rate (no followed cell, or none escaped) keeps its cells on it: S_i = 1."""
    computed = labels != -1
    n = int(computed.sum())
    f = np.full(len(targets), np.nan)
    err = np.full(len(targets), np.nan)
    if n == 0:
        return f, err, math.nan, math.nan
    times = np.asarray(times, dtype=float)
    # a predictable cell counts on its attractor from its capture on; a periodic cell captured
    # after T was still on its way there (a transient) at T
    late = computed & (labels >= 0) & (np.asarray(motion) == Motion.PERIODIC) & (times > periods)
    on_set = float(late.sum())
    var_kappa_set = 0.0
    per_set = []  # (set, sum of 1 - S_i, sum of (T - e_i) S_i, kappa's se)
    for s in sets:
        if s.attractor is not None:
            continue
        at_risk = np.maximum(periods - np.asarray(entry, dtype=float)[s.members], 0.0)
        rate = s.escape
        kappa = rate.kappa if rate is not None and s.escapes and np.isfinite(rate.kappa) else 0.0
        se = rate.err if rate is not None and np.isfinite(rate.err) else 0.0
        stay = np.exp(-kappa * at_risk)
        on_set += float(stay.sum())
        slope = float((at_risk * stay).sum()) / n
        var_kappa_set += (slope * se) ** 2
        per_set.append((s, float((1.0 - stay).sum()), slope, se))
    for i, target in enumerate(targets):
        mass = float(((labels == target) & ~late).sum())
        var_extra = 0.0
        for s, gone, slope, se in per_set:
            if not s.escapes:
                continue
            p = s.share(target)
            mass += gone * p
            var_extra += (gone / n) ** 2 * p * (1 - p) / s.escapes + (p * slope * se) ** 2
        f[i] = mass / n
        err[i] = math.sqrt(max(f[i] * (1 - f[i]), 0.0) / n + var_extra)
    g = on_set / n
    return f, err, g, math.sqrt(max(g * (1 - g), 0.0) / n + var_kappa_set)


__all__ = ["ChaoticSet", "asymptotic_fractions", "fractions_at", "resolve_fates", "wilson"]
