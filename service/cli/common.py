"""What both halves of `pgt` share: the one-line usage errors, the error that carries its exit
code, argument types, the progress line."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from pydantic import ValidationError

from api.client import step_text

if TYPE_CHECKING:
    from worker.run.campaign import Progress

# exit codes (service/cli/__init__.py maps every failure to one of them in one table)
OK, FAILED, BAD_INPUT, UNREACHABLE, INTERRUPTED = 0, 1, 2, 3, 130


class Parser(argparse.ArgumentParser):
    """Usage errors in one line, like every other bad input (subcommands inherit it)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(BAD_INPUT, f"{self.prog}: {message} (see {self.prog} -h)\n")


class CliError(Exception):
    """A failure already worded for the user, with its exit code."""

    def __init__(self, message: str, code: int = BAD_INPUT) -> None:
        super().__init__(message)
        self.code = code


def format_seconds(s: float | None) -> str:
    if s is None:
        return "--:--"
    s = int(s)
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"


def first_line(err: BaseException) -> str:
    if isinstance(err, ValidationError):
        e = err.errors()[0]
        return f"{'.'.join(map(str, e['loc'])) or 'spec'}: {e['msg']}"
    return str(err).splitlines()[0] if str(err) else type(err).__name__


def _whole(text: str, low: int) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if n < low:
        raise argparse.ArgumentTypeError(f"must be >= {low}, got {n}")
    return n


def count(text: str) -> int:
    return _whole(text, 0)


def positive(text: str) -> int:
    return _whole(text, 1)


_drawn = [False]  # the progress bar owns the current stderr line


def eol() -> str:
    """A newline if the progress bar holds the current stderr line, so a message starts its own."""
    return "\n" if _drawn[0] else ""


def bar(p: Progress) -> None:
    _drawn[0] = True
    width = 30
    frac = p.cells_done / max(p.cells_total, 1)
    fill = int(width * frac)
    rate = p.rate or 0.0
    current = p.activity.current if p.activity else None
    phase = f"{current.name} {current.done}/{current.total} {current.unit}{step_text(current.step)}" if current else "done"
    sys.stderr.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {frac:6.1%} {p.blocks_done}/{p.blocks_total} blocks "
                     f"{rate:8.1f} cells/s {phase} ETA {format_seconds(p.eta)}   ")
    sys.stderr.flush()
