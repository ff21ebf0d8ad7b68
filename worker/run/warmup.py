"""Compile (or load from Numba's on-disk cache) every kernel a study and a query use.

`python -m worker.run.warmup` prints one line per step (`step i/n name`) so that the service
can show how far the first compilation is; it takes minutes on 2 cores the first time
(docs/performance.md) and a few seconds once the cache next to the sources holds the machine
code.

`python -m worker.run.warmup --part cells|lanes` compiles every kernel the test suite calls in
two processes at once (tests/conftest.py starts both): "cells" the scalar kernel and the
trajectory kernels, "lanes" the lockstep kernel and the one-planet kernels of the
continuation tests. The lockstep kernel calls the scalar kernel's cell stages, so "lanes"
compiles its own pieces and the one-planet kernels first and waits for "cells" to have put
the cell stages in the cache (`--signal` / `--after`): otherwise both would compile them.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable

from worker.run import lifeline

STEPS = ("kernel imports", "evaluate (fixed)", "evaluate (shooting)", "trajectory")
WAIT_FOR_CELLS_S = 1800.0  # a "cells" part that died: compile the cell stages here after all


def _cells_for(kernel: str | None):  # type: ignore[no-untyped-def]
    """One state repeated as often as a call needs to run on `kernel` (the lockstep kernel runs
    calls of too few cells on the scalar one)."""
    import numpy as np

    import pgtcore
    from pgtcore import _kernel as K

    settings: dict[str, Any] = {"kernel": kernel} if kernel else {}
    cfg = pgtcore.Integration(**settings)
    p = pgtcore.Params()
    y0 = pgtcore.initial_states(p, np.array([1.05]), np.array([0.0]))
    cells = 1
    if cfg.lockstep:
        while not K.runs_in_lanes(cells, cfg.lanes):
            cells += 1
    return p, np.repeat(y0, cells, axis=0), cfg.kernel


def _studies(kernel: str | None, say: Callable[[int, str], None]) -> None:
    """Both methods' kernels (a parallel call runs the same kernels on threads)."""
    import pgtcore

    p, y0, kernel = _cells_for(kernel)
    say(1, STEPS[1])
    pgtcore.evaluate(p, y0, method="fixed", n_transient=1, n_record=2, parallel=False, kernel=kernel)
    say(2, STEPS[2])
    pgtcore.evaluate(p, y0, n_transient=1, transient_budget=2, n_record=2, parallel=False, kernel=kernel)


def run(report: Callable[[int, str], None] | None = None) -> float:
    """What the service uses: its blocks' evaluation on the default kernel, serially (a Dask
    worker's thread), the scalar kernel for slices too small for the lanes and the
    trajectory. Returns seconds."""
    started = time.perf_counter()
    say = report or (lambda i, name: None)
    say(0, STEPS[0])
    import pgtcore

    _studies(None, say)
    say(3, STEPS[3])
    p, y0, _ = _cells_for("scalar")
    _studies("scalar", lambda i, name: None)
    pgtcore.trajectory(p, y0, n_periods=1, n_transient=1, transient_budget=2, n_record=2)
    return time.perf_counter() - started


def _orbit_kernels(n_planets: int) -> None:
    """shoot, monodromy, the stroboscopic and dense series (the continuation's kernels)."""
    import numpy as np

    import pgtcore

    p = pgtcore.Params(n_planets=n_planets)
    y0 = pgtcore.initial_states(p, np.array([1.05]), np.array([0.0]))
    pgtcore.shoot(p, y0, 1)
    pgtcore.monodromy(p, y0[0], 1)
    pgtcore.stroboscopic(p, y0, 1)
    pgtcore.dense_series(p, y0, 1)


def _lockstep_pieces() -> None:
    """The lockstep period at its width: what the lockstep kernel holds beside the cell stages."""
    import numpy as np
    from numba import typeof, types

    import pgtcore
    from pgtcore._kernel import layout
    from pgtcore._kernel import lockstep as L
    from pgtcore.integration import prepare

    p = pgtcore.Params()
    prep = prepare(p, pgtcore.Integration())
    n, W = p.n_planets, L.WIDTH
    nd = 4 * n
    B = np.zeros(L.lane_rows.py_func(n)[12] * W)
    args = (0, B, prep.g, prep.model, np.empty(nd), np.empty(nd), np.zeros(2 * n, dtype=np.int64),
            np.empty((layout.N_WS, nd)), np.empty((3, layout.n_coefficients.py_func(n))), np.empty(2 * n, dtype=np.int64))
    # at the literal n and W at once (a call from Python would type them as int64 first: ~10 s)
    L.lockstep_period.compile((types.literal(n), types.literal(W), *(typeof(a) for a in args)))


def compile_part(part: str, signal: Path | None = None, after: Path | None = None) -> float:
    """Compile one part of every kernel the tests call (see the module's docstring), printing
    each phase's seconds."""
    started = time.perf_counter()
    quiet = lambda i, name: None  # noqa: E731
    import pgtcore

    def phase(name: str, compile_: Callable[[], object]) -> None:
        t = time.perf_counter()
        compile_()
        print(f"{part}: {name} {time.perf_counter() - t:.1f} s", flush=True)

    if part == "cells":
        done = threading.Event()
        if signal is not None:
            watcher = threading.Thread(target=_signal_once_cached, args=(signal, done, time.time()), daemon=True)
            watcher.start()
        phase("scalar studies", lambda: _studies("scalar", quiet))
        done.set()
        if signal is not None:
            signal.touch()
        p, y0, _ = _cells_for("scalar")
        phase("trajectory", lambda: pgtcore.trajectory(p, y0, n_periods=1, n_transient=1, transient_budget=2,
                                                       n_record=2))
        phase("orbit kernels (3 planets)", lambda: _orbit_kernels(3))
    else:
        phase("lockstep period", _lockstep_pieces)
        phase("orbit kernels (1 planet)", lambda: _orbit_kernels(1))
        deadline = time.monotonic() + WAIT_FOR_CELLS_S
        phase("waiting for the cell stages", lambda: _wait(after, deadline))
        phase("lockstep studies", lambda: _studies("lockstep", quiet))
    return time.perf_counter() - started


def _signal_once_cached(signal: Path, done: threading.Event, since: float) -> None:
    """Touch `signal` as soon as the cell stages that the lockstep kernel calls are in Numba's
    cache, while the scalar studies' entry points still compile (~5 s before the phase ends);
    the phase's end touches it anyway (an index this process did not write is not taken)."""
    from pgtcore._kernel.cell import cell_after, cell_begin

    # Numba writes a function's index after its machine code: once the index is there, it loads
    indexes = [Path(getattr(getattr(getattr(d, "_cache", None), "_cache_file", None), "_index_path", ""))
               for d in (cell_begin, cell_after)]
    while not done.wait(0.25):
        if all(i.name and i.exists() and i.stat().st_mtime >= since for i in indexes):
            signal.touch()
            return


def _wait(path: Path | None, deadline: float) -> None:
    while path is not None and not path.exists() and time.monotonic() < deadline:
        time.sleep(0.5)


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m worker.run.warmup", description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("cells", "lanes"), help="one half of the test suite's kernels")
    parser.add_argument("--signal", type=Path, help="cells: a file created once the cell stages are compiled")
    parser.add_argument("--after", type=Path, help="lanes: wait for this file before the lockstep studies")
    args = parser.parse_args()
    lifeline.watch_from_env()  # started by the service: it ends with it (a compile takes minutes)
    if args.part:
        print(f"done {compile_part(args.part, args.signal, args.after):.1f}", flush=True)
        sys.exit(0)

    def report(i: int, name: str) -> None:
        print(f"step {i + 1}/{len(STEPS)} {name}", flush=True)

    seconds = run(report)
    print(f"done {seconds:.1f}", flush=True)
    sys.exit(0)


if __name__ == "__main__":
    main()
