"""Sampled initial values (basin stability): deterministic draws in any state subspace, the
kinematic-constraint projection, and the binomial statistics of basin fractions.

Sample i is a function of (seed, i) only, never of how many samples are drawn or by whom:

* uniform, gaussian: a counter-based generator (numpy's Philox) keyed by the seed and the
  draw block i // DRAW_BLOCK, so any block can be regenerated alone, on any worker;
* sobol: the i-th point of one scrambled Sobol' sequence (scipy.stats.qmc, scrambling seeded
  by the seed), reached by fast-forwarding; rounds are powers of 2, the sequence's balanced
  blocks;
* lhs: a Latin hypercube per round (round r: samples r R .. (r + 1) R - 1, its own key): an
  LHS of N points cannot be extended without redrawing, a sequence of hypercubes can;
* table: the spec's rows.

Pure numpy/scipy, no I/O: the campaign writes the drawn states into the store
(`initial_state`) and the blocks read them from there.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from api.spec import STATE_COORDS, SampleSpec  # api's copy of pgtcore.vocabulary's (tested equal)

DRAW_BLOCK = 1024  # uniform/gaussian: samples per generator key (any value works; fixed forever)


@dataclass(frozen=True)
class Dimension:
    name: str  # x_s (every planet alike), x_s2, ...
    indices: tuple[int, ...]  # state indices it sets
    low: float = 0.0  # uniform/sobol/lhs bounds, or gaussian mean/std
    high: float = 1.0


def coord_indices(name: str, n_planets: int) -> tuple[int, ...]:
    """State indices of a coordinate name: x_s -> every planet's, x_s2 -> planet 2's."""
    # here, not at the top: the queries import this module for its statistics in the API and
    # render processes, which need neither pgtcore nor Numba
    from pgtcore.vocabulary import STATE_INDEX

    block = STATE_INDEX[name[:3]] * n_planets
    if name in STATE_COORDS:
        return tuple(range(block, block + n_planets))
    planet = int(name[3:])
    if not 1 <= planet <= n_planets:
        raise ValueError(f"{name}: there are {n_planets} planets")
    return (block + planet - 1,)


def dimensions(spec: SampleSpec, n_planets: int) -> list[Dimension]:
    """The sampled dimensions in order: a coordinate of every planet is one dimension with
    `planets: all` (every planet takes the value) and N dimensions with `independent`."""
    dims = []
    for name in spec.coords:
        if spec.sampler in ("uniform", "sobol", "lhs"):
            low, high = spec.bounds[name]
        elif spec.sampler == "gaussian":
            low, high = spec.mean[name], spec.std[name]
        else:
            low, high = 0.0, 1.0
        idx = coord_indices(name, n_planets)
        if name in STATE_COORDS and spec.planets == "independent":
            dims.extend(Dimension(f"{name}{i + 1}", (j,), low, high) for i, j in enumerate(idx))
        else:
            dims.append(Dimension(name, idx, low, high))
    return dims


def base_state(spec: SampleSpec, n_planets: int) -> np.ndarray:
    """The state of the coordinates that are not sampled: `fixed` values (a coordinate of
    every planet first, then single planets' values over it), 0 otherwise."""
    y = np.zeros(4 * n_planets)
    for name in sorted(spec.fixed, key=lambda c: c not in STATE_COORDS):
        y[list(coord_indices(name, n_planets))] = spec.fixed[name]
    return y


def _generator(seed: int, *key: int) -> np.random.Generator:
    # Philox is counter-based: (seed, key) is the whole state, no draw order to replay
    return np.random.Generator(np.random.Philox(np.random.SeedSequence(seed, spawn_key=key)))


def unit_draws(spec: SampleSpec, d: int, start: int, stop: int) -> np.ndarray:
    """(stop - start, d) draws: uniform in [0, 1)^d, or standard normal for gaussian."""
    if stop <= start:
        return np.zeros((0, d))
    if spec.sampler == "sobol":
        from scipy.stats import qmc

        engine = qmc.Sobol(d, scramble=True, rng=_generator(spec.seed))
        if start:
            engine.fast_forward(start)
        with warnings.catch_warnings():  # a round is a power of 2; a first draw of n need not be
            warnings.simplefilter("ignore", UserWarning)
            return engine.random(stop - start)
    size = spec.round_size if spec.sampler == "lhs" else DRAW_BLOCK
    parts = []
    for b in range(start // size, (stop - 1) // size + 1):
        g = _generator(spec.seed, b)
        if spec.sampler == "lhs":
            from scipy.stats import qmc

            block = qmc.LatinHypercube(d, rng=g).random(size)
        elif spec.sampler == "gaussian":
            block = g.standard_normal((size, d))
        else:
            block = g.random((size, d))
        lo, hi = max(start, b * size) - b * size, min(stop, (b + 1) * size) - b * size
        parts.append(block[lo:hi])
    return np.concatenate(parts)


def raw_states(spec: SampleSpec, n_planets: int, start: int, stop: int) -> np.ndarray:
    """Samples start .. stop - 1 as full states (rows, 4N), before the constraint projection."""
    dims = dimensions(spec, n_planets)
    y = np.tile(base_state(spec, n_planets), (max(stop - start, 0), 1))
    if spec.sampler == "table":
        rows = np.asarray(spec.rows[start:stop], dtype=float).reshape(-1, len(spec.coords))
        for j, name in enumerate(spec.coords):
            y[:, list(coord_indices(name, n_planets))] = rows[:, j : j + 1]
        return y
    u = unit_draws(spec, len(dims), start, stop)
    for j, dim in enumerate(dims):
        if spec.sampler == "gaussian":
            values = dim.low + dim.high * u[:, j]
        else:
            values = dim.low + (dim.high - dim.low) * u[:, j]
        y[:, list(dim.indices)] = values[:, None]
    return y


def project(y: np.ndarray, n_planets: int, sampled: set[int] | frozenset[int] = frozenset()) -> np.ndarray:
    """Onto the kinematic constraint x_s,i + x_r,i = x_s,j + x_r,j (and velocities): each
    planet's partner coordinate is set to c - other, c the planet mean of the sums, which is
    the smallest change of the partners (least squares) and keeps their planet mean. The
    partner is the ring coordinate, or the sun one where only the ring one is sampled (the
    sampled distribution is kept wherever one coordinate of the pair is free). Rows that
    satisfy the constraint exactly are returned bit for bit."""
    y = np.array(y, dtype=float, copy=True)
    n = n_planets
    for sun in (0, n):  # positions, then velocities
        ring = sun + 2 * n
        sums = y[:, sun : sun + n] + y[:, ring : ring + n]
        c = sums.mean(axis=1, keepdims=True)
        off = np.ptp(sums, axis=1) > 0
        if not off.any():
            continue
        for i in range(n):
            s_i, r_i = sun + i, ring + i
            partner, other = (s_i, r_i) if (r_i in sampled and s_i not in sampled) else (r_i, s_i)
            y[off, partner] = c[off, 0] - y[off, other]
    return y


def sampled_indices(spec: SampleSpec, n_planets: int) -> frozenset[int]:
    return frozenset(i for d in dimensions(spec, n_planets) for i in d.indices)


def draw_states(spec: SampleSpec, n_planets: int, start: int, stop: int) -> np.ndarray:
    """Samples start .. stop - 1 as valid initial states (rows, 4N): drawn and projected onto
    the kinematic constraint; table rows as given (validated by the study, not changed)."""
    y = raw_states(spec, n_planets, start, stop)
    if spec.sampler == "table":
        return y
    return project(y, n_planets, sampled_indices(spec, n_planets))


# -- statistics of basin fractions -------------------------------------------------------------
def fraction_error(count: np.ndarray | float, n: np.ndarray | float) -> np.ndarray:
    """The binomial standard error sqrt(S (1 - S) / N) of a fraction S = count / N (NaN for
    N = 0). Exact for independent random samples; for grids and low-discrepancy sets an
    approximation (docs/campaign.md, "Basin stability")."""
    count = np.asarray(count, dtype=float)
    n = np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = count / n
        return np.where(n > 0, np.sqrt(s * (1 - s) / n), np.nan)


def largest_error(counts: np.ndarray, n: int) -> float:
    """The largest standard error among the fractions of one scan value (every attractor and
    the reserved classes unbounded / undetermined)."""
    counts = np.asarray(counts, dtype=float)
    if n <= 0:
        return float("inf")
    if not counts.size:
        return 0.0
    return float(fraction_error(counts, n).max())


def stop_reason(error: float, n: int, target: float, budget: int) -> str | None:
    """The stopping rule of a scan value (or a group of them, with its largest error) after
    n samples: None to add a round, else 'target' (every fraction's standard error below
    the target) or 'budget' (n reached max_samples first). The target is checked first: a
    budget that happens to reach it counts as reached. All samples on one attractor give an
    error of 0 (S = 1): the binomial estimate cannot see a basin smaller than ~3 / N (the rule
    of three), so a round should be a few hundred samples."""
    if error < target:
        return "target"
    if n >= budget:
        return "budget"
    return None
