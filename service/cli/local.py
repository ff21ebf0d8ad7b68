"""`pgt run`, `pgt info`, `pgt verify`, `pgt migrate`: studies in a store, on a local Dask cluster or a
scheduler, without the service.

The worker, Numba's kernels and Dask are imported when one of these commands runs: the
commands that only talk to a service start in a fraction of the time without them."""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import TYPE_CHECKING, Any

from pydantic import ValidationError

from .common import FAILED, OK, CliError, bar, first_line, positive

if TYPE_CHECKING:
    from worker.store import StudyStore


def local_location(url: str) -> str:
    """A store location as every process sees it: a relative path made absolute here, before
    it is sent to a scheduler (a worker would resolve it against its own directory); URLs
    (s3://, file://, memory://) as they are."""
    return url if "://" in url else os.path.abspath(url)


def open_store(url: str) -> StudyStore:
    """A store that exists and holds a study, or a CliError saying which of the two not."""
    from worker.store import StudyStore

    store = StudyStore(url)
    try:
        store.group("r")
        store.spec()
    except (FileNotFoundError, KeyError) as err:
        raise CliError(f"{url}: no study store there ({type(err).__name__})") from None
    except (ValidationError, ValueError) as err:
        raise CliError(f"{url}: the store's spec is not readable: {first_line(err)}") from None
    return store


def info(args: argparse.Namespace) -> int:
    url = args.store
    store = open_store(url)
    study = store.study()
    done = store.done_blocks()
    n_done = len(done)
    total = len(study.blocks())
    spec = study.spec
    print(f"store       {url}")
    initial = study.initial_values.describe(store.sampling_state())
    print(f"mode        {spec.mode}; scan {spec.scan.name} x {len(study.scan_values)} values "
          f"[{study.scan_values[0]:g} .. {study.scan_values[-1]:g}]; {initial}")
    print(f"cells       {spec.n_cells}; blocks {n_done}/{total} done; chunks {study.chunks}")
    print(f"integration {spec.integration.model_dump()}")
    print(f"code        {store.group('r').attrs.get('code_version')}")
    return OK


def verify(args: argparse.Namespace) -> int:
    from api.spec import load_spec
    from worker.store import StudyStore

    spec = load_spec(args.spec) if args.spec else None
    args.store = local_location(args.store)
    store = StudyStore(args.store)
    if not store.has_data():
        raise CliError(f"{args.store}: no study store there")
    if store.root_readable():
        open_store(args.store)  # a readable root with an unreadable spec is bad input, as for `info`
    report = store.verify(deep=True, repair=args.repair, spec=spec)
    print(f"{args.store}: {report.summary()}")
    if report.clean:
        return OK
    if not args.repair:
        print("pgt: the store is damaged; `pgt verify --repair` recomputes the damaged blocks"
              + ("" if store.root_readable() else " (with --spec FILE: the study's spec, to rebuild its root metadata)"),
              file=sys.stderr)
        return FAILED
    if not store.root_readable():
        raise CliError(f"{args.store}: the root metadata cannot be read; give the study's spec with --spec FILE")
    from worker.run.campaign import run_study

    progress = run_study(args.store, spec, resume=True, scheduler=args.scheduler, n_workers=args.workers,
                         on_progress=bar)
    print(f"\nrepaired: {progress.cells_done} cells in the store", file=sys.stderr)
    return OK


def migrate(args: argparse.Namespace) -> int:
    from worker.store import FORMAT_VERSION, migrate as migrate_store

    open_store(args.store)
    was = migrate_store(args.store)
    if was == FORMAT_VERSION:
        print(f"{args.store}: already store format {FORMAT_VERSION}")
    else:
        print(f"{args.store}: store format {was} -> {FORMAT_VERSION} (names and attributes; no cell recomputed)")
    return OK


def run(args: argparse.Namespace) -> int:
    if not args.resume and not args.study:
        raise CliError("run: give a STUDY file, or --resume")
    args.store = local_location(args.store)
    if args.resume:
        open_store(args.store)
    elif not os.path.exists(args.study):
        raise CliError(f"{args.study}: no such file")
    elif not os.path.isfile(args.study):
        raise CliError(f"{args.study}: not a file")
    from worker.run.campaign import run_study

    started = time.perf_counter()
    progress = run_study(args.store, args.study, resume=args.resume, scheduler=args.scheduler,
                         n_workers=args.workers, on_progress=bar)
    print(f"\n{progress.cells_done} cells in {time.perf_counter() - started:.1f} s -> {args.store}", file=sys.stderr)
    return OK


def add_commands(sub: Any) -> None:
    p_run = sub.add_parser("run", help="run a study (or resume one)")
    p_run.add_argument("study", nargs="?", help="study spec, YAML or JSON file")
    p_run.add_argument("--store", required=True, help="store location: a path or an fsspec URL")
    p_run.add_argument("--resume", action="store_true", help="continue the study already in --store")
    p_run.set_defaults(handler=run)
    p_info = sub.add_parser("info", help="describe a store")
    p_info.add_argument("store")
    p_info.set_defaults(handler=info)
    p_verify = sub.add_parser("verify", help="check every finished block's data against its marker")
    p_verify.add_argument("store")
    p_verify.add_argument("--repair", action="store_true",
                          help="recompute damaged blocks and label the study again (local cluster or --scheduler)")
    p_verify.add_argument("--spec", help="the study's spec (YAML or JSON file): with --repair, rebuilds a root "
                          "metadata that cannot be read")
    p_verify.set_defaults(handler=verify)
    p_migrate = sub.add_parser("migrate", help="rewrite an older store in the current format (names and "
                               "attributes only, where its cells are computed as now)")
    p_migrate.add_argument("store")
    p_migrate.set_defaults(handler=migrate)
    for p in (p_run, p_verify):
        p.add_argument("--scheduler", help="Dask scheduler address (default: a local cluster)")
        p.add_argument("--workers", type=positive, help="local cluster worker processes (default: all cores)")
