"""`pgt`: run, resume, verify and inspect studies from the command line, locally (`run`,
`info`, `verify`) or against a running service (`submit`, `list`, `status`, `wait`,
`cancel`, `resume`, `delete`, `fetch`; `--url` or PGT_URL, else http://127.0.0.1:PGT_PORT,
and `--token` or PGT_API_TOKEN).

    ID=$(pgt submit examples/first_study.yaml)   # prints the study's id only
    pgt wait $ID                                 # progress on stderr; exit 0 once done
    pgt fetch $ID --out first.nc                 # the whole study as NetCDF
    pgt fetch $ID --what basin --value 4.4 --out basin.png

Every bad input ends in one line on stderr, `pgt: <what is wrong>`, and a non-zero exit:
2 for bad input (spec, arguments, store, a request the service refuses), 3 for an
unreachable scheduler or service, 1 for a damaged store found by `verify` or a study that
`wait` saw fail or be cancelled, 130 when interrupted.

A subcommand is a parser and a handler: `sub.add_parser(...)` then
`set_defaults(handler=fn)`, where `fn(args) -> int` (see `_remote_parser` for the service's
options)."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from typing import TYPE_CHECKING

import httpx
from pydantic import ValidationError

from api.client import Client, ServiceError, default_url
from api.spec import SpecFileError, load_spec

if TYPE_CHECKING:
    from worker.store import StudyStore

    from .campaign import Progress

# The local commands (run, info, verify) import the worker, Numba's kernels and Dask when they
# run: the commands that only talk to a service start in a fraction of the time without them.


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


def _whole(text: str, low: int) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if n < low:
        raise argparse.ArgumentTypeError(f"must be >= {low}, got {n}")
    return n


def _count(text: str) -> int:
    return _whole(text, 0)


def _positive(text: str) -> int:
    return _whole(text, 1)


def _open_store(url: str) -> StudyStore:
    """A store that exists and holds a study, or a CliError saying which of the two not."""
    from worker.store import StudyStore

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
    from .campaign import run_study

    progress = run_study(args.store, resume=True, scheduler=args.scheduler, n_workers=args.workers, on_progress=_bar)
    print(f"\nrepaired: {progress.cells_done} cells in the store", file=sys.stderr)
    return 0


# -- against a running service -------------------------------------------------------------
FETCH_FORMATS = {".nc": "netcdf", ".csv": "csv", ".png": "png", ".svg": "svg", ".pdf": "pdf"}
FETCHABLE = {  # what -> (endpoint, formats it comes in, default suffix)
    "dataset": ("export", ("netcdf",), ".nc"),
    "catalogue": ("export", ("csv", "netcdf"), ".csv"),
    "events": ("export", ("csv", "netcdf"), ".csv"),
    "basin": ("basin", ("netcdf", "png", "svg", "pdf"), ".png"),
    "bifurcation": ("bifurcation", ("netcdf", "png", "svg", "pdf"), ".png"),
    **{w: (w, ("png", "svg", "pdf"), ".png") for w in ("fractions", "dsr", "branches", "sections")},
}


def _client(args: argparse.Namespace) -> Client:
    return Client(args.url, token=args.token, timeout=args.timeout_http, retries=args.retries)


def _remote(fn):
    """A handler speaking to the service: its failures as one line with the exit code."""

    def handler(args: argparse.Namespace) -> int:
        try:
            return fn(args, _client(args))
        except ServiceError as err:
            raise CliError(f"{args.url}: {err}", 2 if err.status < 500 else 3) from None
        except (ConnectionError, httpx.HTTPError) as err:
            raise CliError(f"{args.url}: service unreachable ({type(err).__name__})", 3) from None

    return handler


def _status_line(st: dict) -> str:
    p = st["progress"]
    eta = p.get("eta_seconds")
    phase = st.get("phase")
    line = (f"{st['id']} {st['state']}{f' ({phase})' if phase and phase != st['state'] else ''} "
            f"{p['fraction']:.1%} {p['cells_done']}/{p['cells_total']} cells ETA {_format_seconds(eta)}")
    return line + (f" ({st['error']})" if st.get("error") else "")


@_remote
def _submit(args: argparse.Namespace, c: Client) -> int:
    spec = load_spec(args.spec)  # validated here first: a typo is one line before any request
    sid = c.submit(spec.model_dump(exclude_none=True), priority=args.priority, key=args.key)
    print(sid)
    return _wait(args, c, sid) if args.wait else 0


@_remote
def _list(args: argparse.Namespace, c: Client) -> int:
    for st in c.list(state=args.state, limit=args.limit):
        print(f"{_status_line(st)}  {st.get('name') or ''}".rstrip())
    return 0


@_remote
def _status(args: argparse.Namespace, c: Client) -> int:
    st = c.status(args.study_id)
    print(json.dumps(st, indent=1) if args.json else _status_line(st))
    return 0


def _wait(args: argparse.Namespace, c: Client, study_id: str) -> int:
    try:
        st = c.wait(study_id, timeout=args.timeout, progress=not args.quiet)
    except TimeoutError as err:
        raise CliError(str(err), 3) from None
    if st["state"] != "done":
        print(f"pgt: study {study_id} {st['state']}" + (f": {st['error']}" if st.get("error") else ""),
              file=sys.stderr)
        return 1
    print(_status_line(st), file=sys.stderr)
    return 0


@_remote
def _wait_cmd(args: argparse.Namespace, c: Client) -> int:
    return _wait(args, c, args.study_id)


@_remote
def _cancel(args: argparse.Namespace, c: Client) -> int:
    st = c.cancel(args.study_id)
    print(f"{st['id']} {st['state']}" + (" (cancel requested)" if st.get("cancel_requested") else ""))
    return 0


@_remote
def _resume_remote(args: argparse.Namespace, c: Client) -> int:
    st = c.resume(args.study_id)
    print(f"{st['id']} {st['state']}")
    return 0


@_remote
def _delete(args: argparse.Namespace, c: Client) -> int:
    c.delete(args.study_id)
    print(f"{args.study_id} deleted")
    return 0


@_remote
def _fetch(args: argparse.Namespace, c: Client) -> int:
    endpoint, formats, suffix = FETCHABLE[args.what]
    if args.what == "basin" and args.value is None:
        raise CliError("fetch --what basin: give the scan value with --value")
    at = f"-{args.value:g}" if args.value is not None and args.what == "basin" else ""
    out = args.out or f"{args.study_id}-{args.what}{at}{suffix}"
    fmt = FETCH_FORMATS.get(os.path.splitext(out)[1].lower())
    if fmt not in formats:
        wanted = ", ".join(s for s, f in FETCH_FORMATS.items() if f in formats)
        raise CliError(f"--out {out}: {args.what} comes as {wanted}")
    query: dict = {"format": fmt}
    if endpoint == "export":
        query["table"] = args.what
    elif fmt != "netcdf":
        query["dpi"] = args.dpi
    if endpoint == "basin":
        query["value"] = args.value
    if endpoint == "bifurcation":
        query.update({"coord": args.coord, "x": args.x, "y": args.y})  # None: not sent
    try:
        c.download(args.study_id, endpoint, out, **query)
    except ConnectionError:
        raise
    except OSError as err:  # the service answered; the file cannot be written here
        raise CliError(f"--out {out}: cannot write it ({err.strerror or type(err).__name__})") from None
    print(out)
    return 0


def _remote_parser(sub, name: str, help: str, handler, study_id: bool = True) -> argparse.ArgumentParser:
    p = sub.add_parser(name, help=help)
    if study_id:
        p.add_argument("study_id", help="the study's id (as `pgt submit` printed it)")
    p.add_argument("--url", default=default_url(), help="the service (default: $PGT_URL, else "
                   "http://127.0.0.1:$PGT_PORT; now %(default)s)")
    p.add_argument("--token", default=os.environ.get("PGT_API_TOKEN") or None,
                   help="bearer token (default: $PGT_API_TOKEN)")
    p.add_argument("--retries", type=_count, default=3, help="tries after the first on transient failures "
                   "(connection refused, 502/503/504, 429); default %(default)s")
    p.add_argument("--timeout-http", type=float, default=120.0, help=argparse.SUPPRESS)
    p.set_defaults(handler=handler)
    return p


def _add_remote_commands(sub) -> None:
    submit = _remote_parser(sub, "submit", "submit a study to the service; prints its id", _submit, study_id=False)
    submit.add_argument("spec", help="study spec, YAML or JSON file")
    submit.add_argument("--priority", type=int, default=0, help="higher runs first")
    submit.add_argument("--key", help="idempotency key: the same key again gives the same study")
    submit.add_argument("--wait", action="store_true", help="then wait for it (as `pgt wait`)")
    lst = _remote_parser(sub, "list", "list the service's studies, newest first", _list, study_id=False)
    lst.add_argument("--state", choices=("queued", "running", "done", "failed", "cancelled"))
    lst.add_argument("--limit", type=_positive, default=50)
    status = _remote_parser(sub, "status", "one line: state, phase, progress, ETA", _status)
    status.add_argument("--json", action="store_true", help="the whole status as JSON")
    for p in (_remote_parser(sub, "wait", "wait for a study (progress on stderr); exit 1 unless done",
                             _wait_cmd), submit):
        p.add_argument("--timeout", type=float, help="give up after this many seconds (exit 3)")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
    _remote_parser(sub, "cancel", "cancel a queued or running study", _cancel)
    _remote_parser(sub, "resume", "resume a failed or cancelled study of a running service", _resume_remote)
    _remote_parser(sub, "delete", "delete a study that is not running, with its store", _delete)
    fetch = _remote_parser(sub, "fetch", "save results: the dataset (NetCDF), tables (CSV/NetCDF) or figures",
                           _fetch)
    fetch.add_argument("--what", choices=sorted(FETCHABLE), default="dataset", help="default: dataset")
    fetch.add_argument("--out", help="the file; its suffix picks the format (.nc, .csv, .png, .svg, .pdf); "
                       "default ID-WHAT.nc for the dataset, .csv for tables, .png for figures")
    fetch.add_argument("--value", type=float, help="basin: the scan value")
    fetch.add_argument("--coord", help="bifurcation: the stored coordinate (default x_s1)")
    fetch.add_argument("--x", type=float, help="bifurcation: one initial value's x")
    fetch.add_argument("--y", type=float, help="bifurcation: one initial value's y")
    fetch.add_argument("--dpi", type=int, default=150, help="figures: PNG resolution")


def _run(args: argparse.Namespace) -> int:
    if not args.resume and not args.study:
        raise CliError("run: give a STUDY file, or --resume")
    if args.resume:
        _open_store(args.store)
    elif not os.path.exists(args.study):
        raise CliError(f"{args.study}: no such file")
    elif not os.path.isfile(args.study):
        raise CliError(f"{args.study}: not a file")
    from .campaign import run_study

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
    p.set_defaults(handler=_reproduce)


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
    run.set_defaults(handler=_run)
    info = sub.add_parser("info", help="describe a store")
    info.add_argument("store")
    info.set_defaults(handler=lambda args: _info(args.store))
    verify = sub.add_parser("verify", help="check every finished block's data against its marker")
    verify.add_argument("store")
    verify.add_argument("--repair", action="store_true", help="recompute damaged blocks (local cluster or --scheduler)")
    verify.set_defaults(handler=_verify)
    for p in (run, verify):
        p.add_argument("--scheduler", help="Dask scheduler address (default: a local cluster)")
        p.add_argument("--workers", type=_positive, help="local cluster worker processes (default: all cores)")
    _add_remote_commands(sub)
    _add_reproduce(sub)
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except CliError as err:
        print(f"pgt: {err}", file=sys.stderr)
        return err.code
    except KeyboardInterrupt:
        if args.command == "reproduce":
            print("\npgt: interrupted; finished studies are kept, `pgt reproduce` again resumes", file=sys.stderr)
        elif getattr(args, "url", None):
            print("\npgt: interrupted; the study goes on in the service", file=sys.stderr)
        else:
            print(f"{_eol()}pgt: interrupted; finished blocks are kept, continue with --resume", file=sys.stderr)
        return 130
    except (ValidationError, SpecFileError, FileExistsError) as err:  # worker.study.SpecError: a ValueError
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
