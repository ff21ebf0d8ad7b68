"""Compile (or load from Numba's on-disk cache) every kernel a study and a query use.

`python -m worker.warmup` prints one line per step (`step i/n name`) so that the service
can show how far the first compilation is; it takes ~2-4 minutes on 2 cores the first
time and a few seconds once the cache next to the sources holds the machine code.
"""

from __future__ import annotations

import sys
import time
from typing import Callable

STEPS = ("kernel imports", "evaluate (fixed)", "evaluate (shooting)", "trajectory")


def run(report: Callable[[int, str], None] | None = None) -> float:
    """Compile every kernel; `report(i, name)` before step i (0-based). Returns seconds."""
    started = time.perf_counter()
    say = report or (lambda i, name: None)
    say(0, STEPS[0])
    import numpy as np

    import pgtcore

    p = pgtcore.Params()
    y0 = pgtcore.initial_states(p, np.array([1.05]), np.array([0.0]))
    say(1, STEPS[1])
    pgtcore.evaluate(p, y0, method="fixed", n_transient=1, n_record=2, parallel=False)
    say(2, STEPS[2])
    pgtcore.evaluate(p, y0, n_transient=1, transient_budget=2, n_record=2, parallel=False)
    pgtcore.evaluate(p, np.repeat(y0, 2, axis=0), n_transient=1, transient_budget=2, n_record=2, parallel=True)
    say(3, STEPS[3])
    pgtcore.trajectory(p, y0, n_periods=1, n_transient=1, transient_budget=2, n_record=2)
    return time.perf_counter() - started


def main() -> None:
    def report(i: int, name: str) -> None:
        print(f"step {i + 1}/{len(STEPS)} {name}", flush=True)

    seconds = run(report)
    print(f"done {seconds:.1f}", flush=True)
    sys.exit(0)


if __name__ == "__main__":
    main()
