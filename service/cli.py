"""`pgt`: run, resume, verify and inspect studies from the command line.

Every bad input ends in one line on stderr, `pgt: <what is wrong>`, and a non-zero exit:
2 for bad input (spec, arguments, store), 3 for an unreachable scheduler or service,
1 for a damaged store found by `verify`, 130 when interrupted."""

from __future__ import annotations

import argparse
import os
import sys
import time

import httpx
from pydantic import ValidationError

from api.client import Client, ServiceError
from api.spec import SpecFileError
from worker.store import StudyStore
from worker.study import SpecError

from .campaign import Progress, run_study


class _Parser(argparse.ArgumentParser):
    """Usage errors in one line, like every other bad input (subcommands inherit it)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: {message} (see {self.prog} -h)\n")


class CliError(Exception):
    def __init__(self, message: str, code: int = 2) -> None:
        super().__init__(message)
        self.code = code


def _format_seconds(s: float | None) -> str:
    if s is None:
        return "--:--"
    s = int(s)
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"


_drawn = [False]  # the progress bar owns the current stderr line


def _eol() -> str:
    return "\n" if _drawn[0] else ""


def _bar(p: Progress) -> None:
    _drawn[0] = True
    width = 30
    frac = p.cells_done / max(p.cells_total, 1)
    fill = int(width * frac)
    rate = p.cells_done / max(p.elapsed, 1e-9)
    sys.stderr.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {frac:6.1%} {p.blocks_done}/{p.blocks_total} blocks "
                     f"{rate:8.1f} cells/s ETA {_format_seconds(p.eta)}")
    sys.stderr.flush()


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {n}")
    return n


def _open_store(url: str) -> StudyStore:
    """A store that exists and holds a study, or a CliError saying which of the two not."""
    store = StudyStore(url)
    try:
        store.group("r")
        store.spec()
    except (FileNotFoundError, KeyError) as err:
        raise CliError(f"{url}: no study store there ({type(err).__name__})") from None
    except (ValidationError, ValueError) as err:
        raise CliError(f"{url}: the store's spec is not readable: {_first_line(err)}") from None
    return store


def _first_line(err: BaseException) -> str:
    if isinstance(err, ValidationError):
        e = err.errors()[0]
        return f"{'.'.join(map(str, e['loc'])) or 'spec'}: {e['msg']}"
    return str(err).splitlines()[0] if str(err) else type(err).__name__


def _info(url: str) -> int:
    store = _open_store(url)
    study = store.study()
    done = store.done_blocks()
    n_done = len(done)
    total = len(study.blocks())
    spec = study.spec
    print(f"store       {url}")
    if spec.samples is not None:
        smp = spec.samples
        size = f"n {smp.n}" if smp.n is not None else f"target error {smp.target_error:g}, budget {smp.max_samples}"
        initial = (f"samples {smp.sampler} in {', '.join(smp.coords)} ({smp.planets}), seed {smp.seed}, {size}; "
                   f"drawn {store.sampling_state().get('drawn', 0)}")
    else:
        initial = (f"grid {spec.grid.x.coord} x {spec.grid.y.coord} {spec.grid.x.num} x {spec.grid.y.num} "
                   f"({spec.grid.planets})")
    print(f"mode        {spec.mode}; scan {spec.scan.name} x {len(study.scan_values)} values "
          f"[{study.scan_values[0]:g} .. {study.scan_values[-1]:g}]; {initial}")
    print(f"cells       {spec.n_cells}; blocks {n_done}/{total} done; chunks {study.chunks}")
    print(f"integration {spec.integration.model_dump()}")
    print(f"code        {store.group('r').attrs.get('code_version')}")
    return 0


def _verify(args: argparse.Namespace) -> int:
    store = _open_store(args.store)
    report = store.verify(deep=True, repair=args.repair)
    print(f"{args.store}: {report.summary()}")
    if report.clean:
        return 0
    if not args.repair:
        print("pgt: the store is damaged; `pgt verify --repair` recomputes the damaged blocks", file=sys.stderr)
        return 1
    progress = run_study(args.store, resume=True, scheduler=args.scheduler, n_workers=args.workers, on_progress=_bar)
    print(f"\nrepaired: {progress.cells_done} cells in the store", file=sys.stderr)
    return 0


def _resume_remote(args: argparse.Namespace) -> int:
    token = args.token or os.environ.get("PGT_API_TOKEN")
    try:
        st = Client(args.url, token=token, timeout=30)._call("POST", f"/studies/{args.study_id}/resume")
    except ServiceError as err:
        raise CliError(f"{args.url}: {err}", 2 if err.status < 500 else 3) from None
    except (OSError, httpx.HTTPError) as err:
        raise CliError(f"{args.url}: service unreachable ({type(err).__name__})", 3) from None
    print(f"{st['id']} {st['state']}")
    return 0


def _run(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    if not args.resume and not args.study:
        raise CliError("run: give a STUDY file, or --resume")
    if args.resume:
        _open_store(args.store)
    elif not os.path.exists(args.study):
        raise CliError(f"{args.study}: no such file")
    elif not os.path.isfile(args.study):
        raise CliError(f"{args.study}: not a file")
    started = time.perf_counter()
    progress = run_study(args.store, args.study, resume=args.resume, scheduler=args.scheduler,
                         n_workers=args.workers, on_progress=_bar)
    print(f"\n{progress.cells_done} cells in {time.perf_counter() - started:.1f} s -> {args.store}", file=sys.stderr)
    return 0


def _add_reproduce(sub) -> None:
    p = sub.add_parser("reproduce", help="recompute the paper's Sect. 4 and write docs/reproduction.md")
    level = p.add_mutually_exclusive_group()
    level.add_argument("--quick", dest="level", action="store_const", const="quick",
                       help="reduced resolution, ~30 min on 2 cores (default)")
    level.add_argument("--full", dest="level", action="store_const", const="full", help="overnight resolution")
    level.add_argument("--smoke", dest="level", action="store_const", const="smoke",
                       help="the smallest slice, seconds (what the tests run)")
    p.set_defaults(level="quick")
    p.add_argument("--data", default="data/reproduction", help="where the studies' stores go (default %(default)s)")
    p.add_argument("--out", help="the report (default docs/reproduction.md; --full: docs/reproduction-full.md)")
    p.add_argument("--only", help="comma-separated experiments (fig10_eps, fig12_F, fig14_omega, fig17_basins, "
                   "sect42_variants)")
    p.add_argument("--variants", help="comma-separated model variants (default: all; see docs/reproduction.md)")
    p.add_argument("--report-only", action="store_true", help="write the report from the stores there are")
    p.add_argument("--workers", type=_positive, help="local cluster worker processes (default: all cores)")


def _reproduce(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .reproduction import reproduce

    split = lambda text: {x.strip() for x in text.split(",") if x.strip()} if text else None  # noqa: E731
    out = reproduce(args.level, data=Path(args.data), out=Path(args.out) if args.out else None, workers=args.workers,
                    only=split(args.only), variants=split(args.variants), report_only=args.report_only, say=lambda m: print(m, file=sys.stderr))
    print(out)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="pgt", description="parameter-state studies of PGT dynamics")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a study (or resume one)")
    run.add_argument("study", nargs="?", help="study spec, YAML or JSON file")
    run.add_argument("--store", required=True, help="store location: a path or an fsspec URL")
    run.add_argument("--resume", action="store_true", help="continue the study already in --store")
    info = sub.add_parser("info", help="describe a store")
    info.add_argument("store")
    verify = sub.add_parser("verify", help="check every finished block's data against its marker")
    verify.add_argument("store")
    verify.add_argument("--repair", action="store_true", help="recompute damaged blocks (local cluster or --scheduler)")
    for p in (run, verify):
        p.add_argument("--scheduler", help="Dask scheduler address (default: a local cluster)")
        p.add_argument("--workers", type=_positive, help="local cluster worker processes (default: all cores)")
    resume = sub.add_parser("resume", help="resume a failed or cancelled study of a running service")
    resume.add_argument("study_id")
    resume.add_argument("--url", default="http://127.0.0.1:8000", help="the service (default %(default)s)")
    resume.add_argument("--token", help="bearer token (default: $PGT_API_TOKEN)")
    _add_reproduce(sub)
    args = parser.parse_args(argv)
    try:
        if args.command == "reproduce":
            return _reproduce(args)
        if args.command == "info":
            return _info(args.store)
        if args.command == "verify":
            return _verify(args)
        if args.command == "resume":
            return _resume_remote(args)
        return _run(args, parser)
    except CliError as err:
        print(f"pgt: {err}", file=sys.stderr)
        return err.code
    except KeyboardInterrupt:
        print(f"{_eol()}pgt: interrupted; finished blocks are kept, continue with --resume", file=sys.stderr)
        return 130
    except (ValidationError, SpecError, SpecFileError, FileExistsError) as err:
        print(f"{_eol()}pgt: {_first_line(err)}", file=sys.stderr)
        return 2
    except (OSError, TimeoutError) as err:
        where = f" {args.scheduler}" if getattr(args, "scheduler", None) else ""
        print(f"{_eol()}pgt: cannot reach{where or ' the store or cluster'}: {type(err).__name__}: {_first_line(err)}",
              file=sys.stderr)
        return 3
    except ValueError as err:
        print(f"{_eol()}pgt: {_first_line(err)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
