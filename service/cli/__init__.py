"""`pgt`: run, resume, verify and inspect studies from the command line, locally (`run`,
`info`, `verify`, `migrate`: service/cli/local.py) or against a running service (`submit`, `list`,
`status`, `wait`, `cancel`, `resume`, `delete`, `fetch`: service/cli/remote.py; `--url` or
PGT_URL, else http://127.0.0.1:PGT_PORT, and `--token` or PGT_API_TOKEN).

    ID=$(pgt submit examples/first_study.yaml)   # prints the study's id only
    pgt wait $ID                                 # progress on stderr; exit 0 once done
    pgt fetch $ID --out first.nc                 # the whole study as NetCDF
    pgt fetch $ID --what basin --value 4.4 --out basin.png

Every bad input ends in one line on stderr, `pgt: <what is wrong>`, and a non-zero exit
(`EXIT_CODES` below, the one table): 2 for bad input (spec, arguments, store, a request the
service refuses), 3 for an unreachable scheduler or service, 1 for a damaged store found by
`verify` or a study that `wait` saw fail or be cancelled, 130 when interrupted.

A subcommand is a parser and a handler: `sub.add_parser(...)` then
`set_defaults(handler=fn)`, where `fn(args) -> int` (see `remote._parser` for the service's
options). The paper reproduction is not a `pgt` command: it is a research artefact of the
checkout (`make reproduce`, `python -m paper`)."""

from __future__ import annotations

import argparse
import sys
from typing import Callable

import httpx
from pydantic import ValidationError

from api.client import ServiceError
from api.spec import SpecFileError

from . import local, remote
from .common import BAD_INPUT, INTERRUPTED, UNREACHABLE, CliError, Parser, eol, first_line

Message = Callable[[argparse.Namespace, BaseException], str]


def _interrupted(args: argparse.Namespace, err: BaseException) -> str:
    if getattr(args, "url", None):
        return "\npgt: interrupted; the study goes on in the service"
    return f"{eol()}pgt: interrupted; finished blocks are kept, continue with --resume"


def _unreachable(args: argparse.Namespace, err: BaseException) -> str:
    if getattr(args, "url", None) and isinstance(err, (ConnectionError, httpx.HTTPError)):
        return f"pgt: {args.url}: service unreachable ({type(err).__name__})"
    where = f" {args.scheduler}" if getattr(args, "scheduler", None) else ""
    return f"{eol()}pgt: cannot reach{where or ' the store or cluster'}: {type(err).__name__}: {first_line(err)}"


def _refused(args: argparse.Namespace, err: BaseException) -> str:
    return f"pgt: {args.url}: {err}"


def _line(args: argparse.Namespace, err: BaseException) -> str:
    return f"{eol()}pgt: {first_line(err)}"


def _service_code(err: BaseException) -> int:
    assert isinstance(err, ServiceError)
    return BAD_INPUT if err.status < 500 else UNREACHABLE


# Every failure and its exit code, first match wins (ConnectionError is an OSError, SpecFileError
# and worker.study.SpecError are ValueErrors): (exceptions, code or code(err), the stderr line).
EXIT_CODES: tuple[tuple[type[BaseException] | tuple[type[BaseException], ...], int | Callable[[BaseException], int],
                        Message], ...] = (
    (CliError, lambda err: err.code, lambda args, err: f"{eol()}pgt: {err}"),  # type: ignore[attr-defined]
    (KeyboardInterrupt, INTERRUPTED, _interrupted),
    (ServiceError, _service_code, _refused),
    ((ValidationError, SpecFileError, FileExistsError), BAD_INPUT, _line),
    ((OSError, TimeoutError, httpx.HTTPError), UNREACHABLE, _unreachable),
    ((ValueError, httpx.InvalidURL), BAD_INPUT, _line),
    (RecursionError, BAD_INPUT, lambda args, err: f"{eol()}pgt: the input is nested too deeply"),
)


def _reproduce_moved(args: argparse.Namespace) -> int:
    raise CliError("the paper reproduction runs from a checkout: `make reproduce` or `python -m paper "
                   "--quick|--full|--smoke` (same options as before)")


def parser() -> argparse.ArgumentParser:
    p = Parser(prog="pgt", description="parameter-state studies of PGT dynamics")
    sub = p.add_subparsers(dest="command", required=True)
    local.add_commands(sub)
    remote.add_commands(sub)
    moved = sub.add_parser("reproduce", help="moved: `make reproduce` / `python -m paper` in a checkout")
    moved.set_defaults(handler=_reproduce_moved)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["reproduce"]:  # whatever its options were: say where it went
        argv = argv[:1]
    args = parser().parse_args(argv)
    try:
        return args.handler(args)
    except BaseException as err:  # noqa: BLE001 -- mapped by the table; anything else re-raised
        for kinds, code, message in EXIT_CODES:
            if isinstance(err, kinds):
                print(message(args, err), file=sys.stderr)
                return code(err) if callable(code) else code
        raise


__all__ = ["EXIT_CODES", "CliError", "main", "parser"]
