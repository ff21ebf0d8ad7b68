"""The campaign's rounds of a study's initial values: which blocks may run now, and the
rounds after the first wave until the stopping rule holds. The layout of the initial values
(worker/study/initial_values.py) is pure; here it meets the store and the cluster.

A kind of initial values computed in one wave needs nothing here (`Rounds`); sampled initial
values with a target error add rounds of samples (`SampleRounds`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..store import StudyStore
from ..study import Study, sampling
from ..study.initial_values import KINDS, InitialValues, Samples
from .postprocess import sample_counts

if TYPE_CHECKING:
    from distributed import Client

Block = tuple[int, int, int]


class Rounds:
    """One wave of every block (a grid, or samples of a fixed n)."""

    def __init__(self, initial_values: InitialValues) -> None:
        self.initial_values = initial_values
        self.spec = initial_values.spec

    def pending(self, store: StudyStore, todo: list[Block]) -> list[Block]:
        """The blocks of `todo` the campaign may run now."""
        return todo

    def further_rounds(self, study: Study, store: StudyStore, client: Client, run_pending: Callable[[], None],
                       check_stop: Callable[[], None]) -> None:
        """After the first wave: more rounds until the stopping rule holds (`run_pending()`
        computes the pending blocks, `check_stop()` raises when the campaign must stop)."""
        return None


class SampleRounds(Rounds):
    """Samples computed in rounds until every basin fraction's standard error is below the
    target or the budget is spent (or all n in one round)."""

    initial_values: Samples

    def group(self, scan_block: int) -> int:
        """The stopping rule's unit: a scan chunk (its blocks add samples together), or the
        whole scan in continuation mode (a block is a column through every scan value)."""
        return 0 if self.spec.mode == "continuation" else scan_block

    def pending(self, store: StudyStore, todo: list[Block]) -> list[Block]:
        # only the rounds assigned so far; later ones are decided by the stopping rule
        assigned = store.sampling_state().get("assigned", {})
        cx = min(self.spec.store.chunk_x, self.initial_values.samples.capacity)
        return [b for b in todo if b[1] * cx < int(assigned.get(str(self.group(b[0])), 0))]

    def further_rounds(self, study: Study, store: StudyStore, client: Client, run_pending: Callable[[], None],
                       check_stop: Callable[[], None]) -> None:
        """Add rounds of samples until every scan group has stopped.

        Between rounds the fractions of every scan value still running are recomputed over
        its computed samples (a labelling task per value on the cluster); a group stops when
        every fraction of every one of its values has a standard error below the target, or
        when its next round would exceed the budget. Every decision and every drawn sample is
        persisted in the store before the blocks that use it are submitted, so a killed client
        resumes where it was: finishing the round in flight, never redrawing."""
        smp = self.initial_values.samples
        cap = study.shape[1]
        cs, cx, _ = study.chunks
        per_round = cap if smp.target_error is None else smp.round_size  # n: one round of everything
        groups: dict[int, list[int]] = {}
        for bs in range(study.block_grid[0]):
            groups.setdefault(self.group(bs), []).extend(range(bs * cs, min((bs + 1) * cs, study.shape[0])))
        state = store.sampling_state() or {"drawn": 0, "assigned": {}, "stopped": {}, "errors": {}}
        state["group_of"] = [self.group(k // cs) for k in range(study.shape[0])]
        state.setdefault("errors", {})
        while True:
            check_stop()
            active = [g for g in groups if str(g) not in state["stopped"]]
            assigned = {g: int(state["assigned"].get(str(g), 0)) for g in groups}
            looked = [g for g in active if assigned[g] > 0 and smp.target_error is not None]
            if looked:  # the stopping rule over what is computed
                assert smp.target_error is not None  # looked: only groups with a target
                ks = [k for g in looked for k in groups[g]]
                results = client.gather(client.map(sample_counts, [store.url] * len(ks), ks,
                                                   [assigned[self.group(k // cs)] for k in ks],
                                                   [store.storage_options] * len(ks), pure=False))
                errors = {k: sampling.largest_error(np.array(c), n) for k, (c, n) in zip(ks, results)}
                state["errors"].update({str(k): e for k, e in errors.items()})
                for g in looked:
                    reason = sampling.stop_reason(max(errors[k] for k in groups[g]), assigned[g], smp.target_error,
                                                  cap)
                    if reason is not None:
                        state["stopped"][str(g)] = reason
            elif smp.target_error is None:
                for g in active:
                    if assigned[g] >= cap:
                        state["stopped"][str(g)] = "n"
            active = [g for g in groups if str(g) not in state["stopped"]]
            if not active:
                store.save_sampling_state(state)
                return
            new = {g: min(cap, assigned[g] + per_round) for g in active}
            need = max(new.values())
            drawn = int(state.get("drawn", 0))
            for start in range(drawn, need, max(per_round, cx)):  # draw and store before any block reads them
                stop = min(need, start + max(per_round, cx))
                store.write_samples(start, self.initial_values.states(slice(start, stop), slice(0, 1)))
                state["drawn"] = stop
                store.save_sampling_state(state)
            for g in active:
                state["assigned"][str(g)] = new[g]
            store.save_sampling_state(state)
            run_pending()


# the strategy's kind (worker.study.initial_values.KINDS) -> its rounds
ROUNDS: dict[str, type[Rounds]] = {"grid": Rounds, "samples": SampleRounds}
assert set(ROUNDS) == set(KINDS)


def rounds(study: Study) -> Rounds:
    """The rounds of the study's kind of initial values."""
    return ROUNDS[study.initial_values.kind](study.initial_values)
