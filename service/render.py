"""PNG plots and trajectories rendered in a small pool of worker processes.

Rendering is CPU- and GIL-bound (~0.4 s a basin map) and a trajectory integrates the model:
in the API process either would stall every other request, status and health included.
Here they queue for a bounded number of processes; beyond `queue` waiting renders the
service answers 503 at once instead of letting requests pile up. Finished PNGs are cached
per study version, so a dashboard polling a done study renders each plot once.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import threading
from collections import OrderedDict
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from worker import queries

from . import plots


class Busy(Exception):
    """More renders are waiting than the pool accepts."""


class RenderFailed(Exception):
    """The render raised in its process (typically a store chunk that cannot be decoded)."""


def basin_png(store: str, value: float, xlabel: str, ylabel: str) -> bytes:
    labels = queries.basin(store, value)
    return plots.basin_png(labels, labels.attrs["catalogue"], xlabel, ylabel)


def bifurcation_png(store: str, coord: str, x: float | None, y: float | None, scan_name: str) -> bytes:
    points = queries.bifurcation(store, coord, x, y).load()
    return plots.bifurcation_png(points, scan_name, coord)


def dsr_png(store: str, scan_name: str) -> bytes:
    ds = queries.open_study(store)
    mean = ds.dsr.mean(dim=("x", "y")).values
    branches = {}
    if "attractor_branch" in ds:
        curve = queries.dsr_curve(ds)
        branches = {int(b): curve.sel(branch=b).values for b in curve.branch.values}
    return plots.dsr_png(ds.scan.values, mean, branches, scan_name)


def trajectory(spec: dict, scan: float, x: float, y: float, periods: int, png: bool) -> Any:
    tr = queries.cell_trajectory(spec, scan, x, y, periods)
    if png:
        return plots.phase_png(tr["x_s1"], tr["v_s1"], tr["poincare"]["x_s1"], tr["poincare"]["v_s1"],
                               tr["backlash"], f"{tr['scan_name']} = {tr['scan']:g}: {tr['motion']}")
    return {k: v for k, v in tr.items() if k not in ("backlash", "scan_name")}


def _lower_priority() -> None:
    # on a small machine the renders compete with the API process for the cores: status
    # and health must win that competition
    try:
        os.nice(10)
    except OSError:
        pass


class Renderer:
    def __init__(self, processes: int, queue: int, cache_bytes: int = 64 * 2**20) -> None:
        # spawn: the API process has threads (Dask client, orchestrator); fork would copy their locks
        self._pool = ProcessPoolExecutor(processes, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_lower_priority)
        self._slots = threading.BoundedSemaphore(processes + queue)
        self._cache: OrderedDict[tuple, bytes] = OrderedDict()
        self._cache_bytes = cache_bytes
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    async def run(self, key: tuple | None, fn, *args) -> Any:
        if key is not None:
            with self._lock:
                if key in self._cache:
                    self._cache.move_to_end(key)
                    self.hits += 1
                    return self._cache[key]
        if not self._slots.acquire(blocking=False):
            raise Busy()
        try:
            result = await asyncio.wrap_future(self._pool.submit(fn, *args))
        except Exception as err:
            raise RenderFailed(f"{type(err).__name__}: {err}") from err
        finally:
            self._slots.release()
        if key is not None and isinstance(result, bytes):
            with self._lock:
                self.misses += 1
                self._cache[key] = result
                while sum(map(len, self._cache.values())) > self._cache_bytes and len(self._cache) > 1:
                    self._cache.popitem(last=False)
        return result

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
