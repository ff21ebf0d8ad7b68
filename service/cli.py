"""`pgt`: run, resume and inspect studies from the command line."""

from __future__ import annotations

import argparse
import sys
import time

from pydantic import ValidationError

from worker.store import StudyStore
from worker.study import SpecError

from .campaign import Progress, run_study


def _format_seconds(s: float | None) -> str:
    if s is None:
        return "--:--"
    s = int(s)
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _bar(p: Progress) -> None:
    width = 30
    frac = p.cells_done / max(p.cells_total, 1)
    fill = int(width * frac)
    rate = p.cells_done / max(p.elapsed, 1e-9)
    sys.stderr.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {frac:6.1%} {p.blocks_done}/{p.blocks_total} blocks "
                     f"{rate:8.1f} cells/s ETA {_format_seconds(p.eta)}")
    sys.stderr.flush()


def _info(url: str) -> int:
    store = StudyStore(url)
    study = store.study()
    done = store.done_blocks()
    n_done = len(done)
    total = len(study.blocks())
    spec = study.spec
    print(f"store       {url}")
    print(f"mode        {spec.mode}; scan {spec.scan.name} x {len(study.scan_values)} values "
          f"[{study.scan_values[0]:g} .. {study.scan_values[-1]:g}]; grid {spec.grid.x.coord} x {spec.grid.y.coord} "
          f"{spec.grid.x.num} x {spec.grid.y.num} ({spec.grid.planets})")
    print(f"cells       {spec.n_cells}; blocks {n_done}/{total} done; chunks {study.chunks}")
    print(f"integration {spec.integration.model_dump()}")
    print(f"code        {store.group('r').attrs.get('code_version')}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="pgt", description="parameter-state studies of PGT dynamics")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a study (or resume one)")
    run.add_argument("study", nargs="?", help="study spec, YAML or JSON file")
    run.add_argument("--store", required=True, help="store location: a path or an fsspec URL")
    run.add_argument("--scheduler", help="Dask scheduler address (default: a local cluster)")
    run.add_argument("--workers", type=int, help="local cluster worker processes (default: all cores)")
    run.add_argument("--resume", action="store_true", help="continue the study already in --store")
    info = sub.add_parser("info", help="describe a store")
    info.add_argument("store")
    args = parser.parse_args(argv)
    if args.command == "info":
        return _info(args.store)
    if not args.resume and not args.study:
        parser.error("run: give a STUDY file, or --resume")
    started = time.perf_counter()
    try:
        progress = run_study(args.store, args.study, resume=args.resume, scheduler=args.scheduler,
                             n_workers=args.workers, on_progress=_bar)
    except (ValidationError, SpecError, FileExistsError, ValueError) as err:
        print(f"\npgt: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\npgt: interrupted; finished blocks are kept, continue with --resume", file=sys.stderr)
        return 130
    print(f"\n{progress.cells_done} cells in {time.perf_counter() - started:.1f} s -> {args.store}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
