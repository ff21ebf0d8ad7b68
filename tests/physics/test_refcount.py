"""pgtcore's calls leave nothing for the cyclic collector: what one call allocates (the
step grid, its coefficient table, the dense samples: ~50 MB a period at 1e5 steps) is freed
by reference counting when the caller drops the result.

Before the kernels were entered through LiteralEntry (pgtcore/_kernel/cache.py), each call
went through Numba's dispatcher, which raised and caught ForceLiteralArg on every call: ~10,000
objects of compiler state in reference cycles per call, freed only when the cyclic collector
ran (it counts objects, not bytes), and the service collected by hand after each trajectory
piece and slow block slice. These tests fail if a call leaves a cycle again."""

from __future__ import annotations

import gc

import numpy as np
import pytest

import pgtcore

PARAMS = pgtcore.Params(omega=4.4, eps1=0.14, eps2=0.14, F1=0.1, F2=0.1)
SHOOTING = {"n_transient": 2, "transient_budget": 8, "n_record": 4, "probe_start": 0, "steps_per_period": 512}
CALLS = {
    "evaluate (shooting, settled)": lambda y: pgtcore.evaluate(PARAMS, y, parallel=False, **SHOOTING),
    "evaluate (fixed)": lambda y: pgtcore.evaluate(PARAMS, y, parallel=False, method="fixed", n_transient=2,
                                                    n_record=4, steps_per_period=512),
    "evaluate (lockstep)": lambda y: pgtcore.evaluate(PARAMS, np.repeat(y, 12, axis=0), parallel=False,
                                                       kernel="lockstep", **SHOOTING),
    "evaluate (parallel)": lambda y: pgtcore.evaluate(PARAMS, np.repeat(y, 2, axis=0), threads=2, **SHOOTING),
    "dense_series": lambda y: pgtcore.dense_series(PARAMS, y, 2, steps_per_period=512),
    "stroboscopic": lambda y: pgtcore.stroboscopic(PARAMS, y, 3, steps_per_period=512),
    "trajectory": lambda y: pgtcore.trajectory(PARAMS, y, n_periods=2, **SHOOTING),
}


def _state() -> np.ndarray:
    return pgtcore.initial_states(PARAMS, np.array([0.5]), np.array([0.0]))


def _rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


# an event loop that an earlier test module left running on a thread of this xdist worker (a
# Dask client's, tornado's) makes cycles of its own while the calls run: a group of garbage
# holding one of its objects is that loop's, not the call's
_EVENT_LOOP_MODULES = ("asyncio", "_asyncio", "tornado", "distributed")  # not concurrent: evaluate's own pool


def _not_an_event_loops(found: list) -> list:
    """The objects of `found` outside every connected group (by references among them) that
    holds an object of an event loop's module."""
    index = {id(o): i for i, o in enumerate(found)}
    parent = list(range(len(found)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, o in enumerate(found):
        for r in gc.get_referents(o):
            j = index.get(id(r))
            if j is not None:
                parent[root(i)] = root(j)
    loops = {root(i) for i, o in enumerate(found)
             if (type(o).__module__ or "").split(".")[0] in _EVENT_LOOP_MODULES}
    return [o for i, o in enumerate(found) if root(i) not in loops]


def _cyclic_garbage(call) -> list:
    """What the cyclic collector would find after three calls (with automatic collection off),
    less an event loop's own (`_not_an_event_loops`)."""
    y = _state()
    call(y)  # the first call per argument types may compile and look up the overload
    gc.collect()
    gc.disable()
    try:
        for _ in range(3):
            call(y)
        gc.set_debug(gc.DEBUG_SAVEALL)
        gc.collect()
        found = _not_an_event_loops(list(gc.garbage))
    finally:
        gc.set_debug(0)
        gc.garbage.clear()
        gc.enable()
    return found


@pytest.mark.parametrize("name", list(CALLS))
def test_a_call_leaves_no_reference_cycle(name):
    found = _cyclic_garbage(CALLS[name])
    kinds = sorted({type(o).__name__ for o in found})
    assert not found, f"{name}: {len(found)} objects in reference cycles per three calls ({kinds[:12]})"


def test_memory_of_repeated_long_series_stays_flat_without_the_cyclic_collector():
    """Ten one-period series at 1e5 steps a period (each: a 1e5-row step table and ~10 MB of
    samples) with the collector off: the process grows by less than two calls' worth, where
    a table kept alive per call would add ten."""
    y = _state()
    t, s = pgtcore.dense_series(PARAMS, y, 1, steps_per_period=100_000)
    one_call = t.nbytes + s.nbytes
    del t, s
    gc.collect()
    gc.disable()
    try:
        before = _rss()
        for _ in range(10):
            t, s = pgtcore.dense_series(PARAMS, y, 1, steps_per_period=100_000)
            del t, s
        grown = _rss() - before
    finally:
        gc.enable()
    assert grown < 2 * one_call, f"+{grown / 2**20:.0f} MiB over ten calls of {one_call / 2**20:.0f} MiB of samples"
