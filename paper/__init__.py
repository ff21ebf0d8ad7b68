"""Reproduce the paper's Sect. 4 through the product: its experiments as study specs
(examples/paper/), run by the campaign engine under each model variant, and a report that
states every checkable claim with the computed verdict (docs/reproduction.md).

A research artefact of this checkout, not part of the installed service: it finds its specs
beside itself (`ROOT / "examples" / "paper"`) and writes where it is told; the defaults are
this checkout's `data/reproduction/` and `docs/`, whatever the working directory. Run it with
`make reproduce` or `python -m paper --quick|--full|--smoke` (`python -m paper -h`)."""

from __future__ import annotations

from pathlib import Path

from .experiments import DEFAULT_DATA, EXPERIMENT, EXPERIMENTS, LEVELS, ROOT, VARIANTS
from .report import write
from .run import Say, run_all

DOCS = ROOT / "docs"


def default_report(level: str) -> Path:
    """Where the report of `level` goes unless told otherwise: this checkout's docs/."""
    return DOCS / ("reproduction.md" if level == "quick" else f"reproduction-{level}.md")


def reproduce(level: str = "quick", *, data: Path = DEFAULT_DATA, out: Path | None = None, workers: int | None = None,
              only: set[str] | None = None, variants: set[str] | None = None, report_only: bool = False, say: Say = print) -> Path:
    """Run (or reuse) the studies of `level`, then write the report; returns its path."""
    if level not in LEVELS:
        raise ValueError(f"level: one of {LEVELS}, got {level!r}")
    unknown = (only or set()) - set(EXPERIMENT)
    if unknown:
        raise ValueError(f"only: unknown experiment(s) {', '.join(sorted(unknown))}; known: {', '.join(EXPERIMENT)}")
    wrong = (variants or set()) - {v.key for v in VARIANTS}
    if wrong:
        raise ValueError(f"variants: unknown {', '.join(sorted(wrong))}; known: {', '.join(v.key for v in VARIANTS)}")
    if not report_only:
        run_all(level, Path(data), workers=workers, only=only, variants=variants, say=say)
    out = Path(out) if out else default_report(level)
    say(f"writing {out}")
    return write(Path(data), level, out)


__all__ = ["EXPERIMENTS", "LEVELS", "VARIANTS", "default_report", "reproduce"]
