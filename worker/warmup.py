"""Compile (or load from Numba's on-disk cache) every kernel a study and a query use.

`python -m worker.warmup` prints one line per step (`step i/n name`) so that the service
can show how far the first compilation is; it takes ~2-4 minutes on 2 cores the first
time and a few seconds once the cache next to the sources holds the machine code.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Callable, Literal

STEPS = ("kernel imports", "evaluate (fixed)", "evaluate (shooting)", "trajectory")


def run(report: Callable[[int, str], None] | None = None, kernel: Literal["scalar", "lockstep"] | None = None) -> float:
    """Without `kernel`: what the service uses (the default kernel's studies and the scalar
    trajectory); with it, that kernel's studies only (and the trajectory for "scalar"), so
    that two processes can compile the two kernels at once."""
    trajectory = kernel in (None, "scalar")
    return _compile(report, kernel, trajectory)


def _compile(report: Callable[[int, str], None] | None, kernel: str | None, trajectory: bool) -> float:
    """Compile every kernel a study of `kernel` uses; `report(i, name)` before step i
    (0-based). Returns seconds. The lockstep kernels compile separately from the scalar
    ones (another process may compile those at the same time: Numba's cache files are
    written whole, by rename)."""
    started = time.perf_counter()
    say = report or (lambda i, name: None)
    say(0, STEPS[0])
    import numpy as np

    import pgtcore
    from pgtcore.integration import DEFAULT_KERNEL

    kernel = kernel or DEFAULT_KERNEL
    p = pgtcore.Params()
    y0 = pgtcore.initial_states(p, np.array([1.05]), np.array([0.0]))
    say(1, STEPS[1])
    pgtcore.evaluate(p, y0, method="fixed", n_transient=1, n_record=2, parallel=False, kernel=kernel)
    say(2, STEPS[2])
    pgtcore.evaluate(p, y0, n_transient=1, transient_budget=2, n_record=2, parallel=False, kernel=kernel)
    pgtcore.evaluate(p, np.repeat(y0, 2, axis=0), n_transient=1, transient_budget=2, n_record=2, parallel=True,
                     kernel=kernel)
    say(3, STEPS[3])
    if trajectory:  # a trajectory steps one cell, on the scalar kernel whatever the study's
        pgtcore.trajectory(p, y0, n_periods=1, n_transient=1, transient_budget=2, n_record=2)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m worker.warmup", description=__doc__.splitlines()[0])
    parser.add_argument("--kernel", choices=("scalar", "lockstep"), help="default: the process's (PGT_KERNEL)")
    kernel = parser.parse_args().kernel

    def report(i: int, name: str) -> None:
        print(f"step {i + 1}/{len(STEPS)} {name}", flush=True)

    seconds = run(report, kernel)
    print(f"done {seconds:.1f}", flush=True)
    sys.exit(0)


if __name__ == "__main__":
    main()
