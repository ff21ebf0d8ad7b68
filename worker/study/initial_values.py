"""A study's initial values, one strategy per kind: a regular grid of two state coordinates,
or samples drawn in any state subspace. Everything that depends on the kind asks its
strategy: the names of the store's x and y axes, the states a tile starts from, which cells
a basin fraction counts, and whether there is a basin map over (x, y). A new kind of initial
values is a spec class in api/spec/ and a class here (`KINDS`), and, if the campaign
computes it in rounds, its rounds in worker/run/rounds.py (`ROUNDS`).

Both kinds lay their values out along the store's (x, y): a grid as its two axes, samples
along x (the sample index) with y of size 1, so blocks, labels, events and queries treat
them alike."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from api.spec import INITIAL_VALUES, GridSpec, SampleSpec, StudySpec, initial_values_kind
from pgtcore.vocabulary import NOT_COMPUTED_LABEL, STATE_INDEX, constraint_violation

from . import sampling
from .errors import SpecError

if TYPE_CHECKING:
    import zarr

    from .study import Study


class InitialValues(ABC):
    """The initial values of one study (`study.initial_values`)."""

    kind: ClassVar[str]  # the spec's field that defines them

    def __init__(self, spec: StudySpec, n_planets: int) -> None:
        self.spec = spec
        self.n_planets = n_planets

    @abstractmethod
    def describe(self, sampling_state: dict) -> str:
        """One line for `pgt info` (`sampling_state`: the store's, StudyStore.sampling_state)."""

    # -- layout ---------------------------------------------------------------------------
    @abstractmethod
    def axis_names(self) -> tuple[tuple[str, str], tuple[str, str]]:
        """(long name, units or description) of the store's x and y coordinates."""

    def create(self, root: zarr.Group, compressor: Any) -> None:
        """Arrays of their own in a new store (none for a grid)."""
        return None

    # -- states ---------------------------------------------------------------------------
    @abstractmethod
    def states(self, xs: slice, ys: slice) -> np.ndarray:
        """States (len(xs) * len(ys), 4N) of a tile, x-major, from the spec."""

    def block_states(self, root: zarr.Group, xs: slice, ys: slice) -> np.ndarray:
        """The states a block integrates (what the store says they are)."""
        return self.states(xs, ys)

    def cell_state(self, ds: Any, i: int, j: int) -> np.ndarray:
        """The initial state (1, 4N) of the cell at store indices (i, j)."""
        return self.states(slice(i, i + 1), slice(j, j + 1))

    def validate(self, study: Study) -> None:
        """Checks against the model (planet numbers, the kinematic constraint, the subspace);
        raises SpecError at the field at fault."""
        return None

    # -- fractions ------------------------------------------------------------------------
    def counted(self, labels: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
        """For labels (scan, cells): the cells each scan value's fractions are over, and the
        reserved labels that get a fraction of their own."""
        return np.full(labels.shape[0], labels.shape[1]), (-2, -3, -1)

    def stop_tables(self, study: Study, sampling_state: dict | None) -> dict[str, tuple[list[str], tuple[str, ...]]]:
        """String arrays the post-processing stores about why each scan value has the cells it has."""
        return {}


class Grid(InitialValues):
    """A regular grid of two state coordinates (x, y); the other coordinates fixed. 'all':
    every planet takes the grid and fixed values. 'first': planet 1 takes the grid values,
    the others the fixed ones, and the kinematic constraint x_s1 + x_r1 = x_sj + x_rj (same
    for velocities) is met by planet 1's partner coordinate (a physical rotation of planet
    1), or by the other planets' ring coordinate when both are on the grid."""

    kind = "grid"

    @property
    def grid(self) -> GridSpec:
        assert self.spec.grid is not None  # chosen by KINDS
        return self.spec.grid

    def describe(self, sampling_state: dict) -> str:
        g = self.grid
        return f"grid {g.x.coord} x {g.y.coord} {g.x.num} x {g.y.num} ({g.planets})"

    def axis_names(self) -> tuple[tuple[str, str], tuple[str, str]]:
        g = self.grid
        return ((g.x.coord + "1", "dimensionless (units of D0)"), (g.y.coord + "1", "dimensionless (units of D0)"))

    def states(self, xs: slice, ys: slice) -> np.ndarray:
        g = self.grid
        xv, yv = np.meshgrid(g.x.array()[xs], g.y.array()[ys], indexing="ij")
        on_grid: dict[str, np.ndarray] = {g.x.coord: xv.ravel(), g.y.coord: yv.ravel()}
        cells = xv.size
        n = self.n_planets
        y = np.empty((cells, 4 * n))

        def put(coord: str, first: np.ndarray | float, others: np.ndarray | float) -> None:
            i = STATE_INDEX[coord] * n
            y[:, i] = first
            y[:, i + 1 : i + n] = np.broadcast_to(np.asarray(others, dtype=float).reshape(-1, 1) if np.ndim(others) else others, (cells, n - 1))

        for sun, ring in (("x_s", "x_r"), ("v_s", "v_r")):
            fs, fr = g.values_of(sun), g.values_of(ring)
            a, b = on_grid.get(sun), on_grid.get(ring)
            if g.planets == "all":
                put(sun, a if a is not None else fs, a if a is not None else fs)
                put(ring, b if b is not None else fr, b if b is not None else fr)
            elif a is None and b is None:
                put(sun, fs, fs)
                put(ring, fr, fr)
            elif b is None:
                assert a is not None  # one of the two is on the grid
                put(sun, a, fs)
                put(ring, fs + fr - a, fr)
            elif a is None:
                put(ring, b, fr)
                put(sun, fs + fr - b, fs)
            else:
                put(sun, a, fs)
                put(ring, b, a + b - fs)
        return y

    def validate(self, study: Study) -> None:
        if self.spec.integration.subspace == "symmetric" and self.grid.planets != "all":
            raise SpecError("integration.subspace", "'symmetric' needs grid.planets: all (every planet alike)")


class Samples(InitialValues):
    """Samples drawn deterministically from (seed, index) in any state subspace and projected
    onto the kinematic constraint (worker.study.sampling), stored in the store's `initial_state`
    as they are drawn; computed in rounds until every basin fraction's standard error is
    below the target or the budget is spent (or all n in one round)."""

    kind = "samples"

    @property
    def samples(self) -> SampleSpec:
        assert self.spec.samples is not None  # chosen by KINDS
        return self.spec.samples

    def describe(self, sampling_state: dict) -> str:
        smp = self.samples
        size = f"n {smp.n}" if smp.n is not None else f"target error {smp.target_error:g}, budget {smp.max_samples}"
        return (f"samples {smp.sampler} in {', '.join(smp.coords)} ({smp.planets}), seed {smp.seed}, {size}; "
                f"drawn {sampling_state.get('drawn', 0)}")

    def axis_names(self) -> tuple[tuple[str, str], tuple[str, str]]:
        return (("sample", "index of the sampled initial value (its state: initial_state)"),
                ("y", "a single column: sampled initial values have no second axis"))

    def create(self, root: zarr.Group, compressor: Any) -> None:
        n = self.n_planets
        capacity, chunk = self.samples.capacity, min(self.spec.store.chunk_x, self.samples.capacity)
        # capacity = n or the budget: zarr writes no chunk that is never written, so the
        # unused part of a budget costs nothing
        arr = root.create_array("initial_state", shape=(capacity, 4 * n), chunks=(chunk, 4 * n), dtype="f8",
                                fill_value=np.nan, compressors=compressor,
                                dimension_names=(self.spec.dimension_names()["x"], "state"))  # store format 4
        arr.attrs["description"] = ("sampled initial state (x_s1..x_sN, v_s1..v_sN, x_r1..x_rN, v_r1..v_rN), "
                                    "on the kinematic constraint; NaN: not drawn (yet)")

    def states(self, xs: slice, ys: slice) -> np.ndarray:
        start = xs.start or 0
        stop = self.samples.capacity if xs.stop is None else min(xs.stop, self.samples.capacity)
        return sampling.draw_states(self.samples, self.n_planets, start, stop)

    def block_states(self, root: zarr.Group, xs: slice, ys: slice) -> np.ndarray:
        # the stored samples: a block never draws (a resume adds samples, never redraws them)
        stored: Any = root["initial_state"]  # a zarr.Array
        states = stored[xs]
        if not np.isfinite(states).all():
            raise RuntimeError(f"samples {xs.start}..{xs.stop - 1} are not in the store yet")
        return states

    def cell_state(self, ds: Any, i: int, j: int) -> np.ndarray:
        return np.asarray(ds.initial_state.isel(x=i).values, dtype=float)[None, :]

    def validate(self, study: Study) -> None:
        """Planet numbers against the model's N; table rows on the kinematic constraint (a
        row is never changed: a state the user gave is computed as given or refused)."""
        smp = self.samples
        if self.spec.integration.subspace == "symmetric" and (
                smp.planets != "all" or any(c not in STATE_INDEX for c in [*smp.coords, *smp.fixed])):
            # sampled states must stay in the symmetric subspace: every planet alike
            raise SpecError("integration.subspace", "'symmetric' needs samples.planets: all and only coordinates "
                            "of every planet (x_s, v_s, x_r, v_r) in samples.coords and samples.fixed")
        n = self.n_planets
        for what, names in (("samples.coords", smp.coords), ("samples.fixed", list(smp.fixed))):
            for name in names:
                try:
                    sampling.coord_indices(name, n)
                except ValueError as err:
                    raise SpecError(what, str(err)) from None
        if smp.sampler == "table":
            rows = sampling.raw_states(smp, n, 0, smp.capacity)
            bad = constraint_violation(rows, n)
            if bad.size:
                raise SpecError(f"samples.rows[{int(bad[0])}]",
                                "violates the kinematic constraint x_s,i + x_r,i = x_s,j + x_r,j (and for the "
                                "velocities) with the fixed values; such a state never converges (docs/model.md)")

    # -- fractions --------------------------------------------------------------------------
    def counted(self, labels: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
        # over the N samples each scan value computed, not the store's capacity
        return (labels != NOT_COMPUTED_LABEL).sum(axis=1), (-2, -3)

    def stop_tables(self, study: Study, sampling_state: dict | None) -> dict[str, tuple[list[str], tuple[str, ...]]]:
        """Why each scan value has the samples it has: `n` (the count the spec asked for),
        `target` (every fraction's standard error below the target), `budget` (max_samples
        spent first) or `incomplete` (the campaign did not finish its rounds)."""
        state = sampling_state or {}
        stopped = state.get("stopped", {})
        group_of = state.get("group_of", [])
        out = []
        for k in range(study.shape[0]):
            g = str(group_of[k]) if k < len(group_of) else None
            out.append(stopped.get(g, "incomplete") if g is not None else "incomplete")
        return {"sample_stop": (out, ("scan",))}


# the spec's field of each kind (api.spec.INITIAL_VALUES) -> its strategy
KINDS: dict[str, type[InitialValues]] = {cls.kind: cls for cls in (Grid, Samples)}
assert set(KINDS) == set(INITIAL_VALUES)


def initial_values(spec: StudySpec, n_planets: int) -> InitialValues:
    """The strategy of the one initial-values field the spec sets."""
    return KINDS[initial_values_kind(spec)](spec, n_planets)
