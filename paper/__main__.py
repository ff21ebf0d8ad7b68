"""`python -m paper`: recompute the paper's Sect. 4 and write its report (`make reproduce`
runs `--quick`). Exit codes as `pgt`'s: 2 for bad arguments, 130 when interrupted."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import DEFAULT_DATA, default_report, reproduce


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {n}")
    return n


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m paper",
                                description="recompute the paper's Sect. 4 and write docs/reproduction.md")
    level = p.add_mutually_exclusive_group()
    level.add_argument("--quick", dest="level", action="store_const", const="quick",
                       help="reduced resolution, ~30 min on 2 cores (default)")
    level.add_argument("--full", dest="level", action="store_const", const="full", help="overnight resolution")
    level.add_argument("--smoke", dest="level", action="store_const", const="smoke",
                       help="the smallest slice, seconds (what the tests run)")
    p.set_defaults(level="quick")
    p.add_argument("--data", type=Path, default=DEFAULT_DATA,
                   help="where the studies' stores go (default: this checkout's data/reproduction)")
    p.add_argument("--out", type=Path, help=f"the report (default {default_report('quick')}; --full: "
                   "reproduction-full.md beside it); its figures go to the folder of its stem")
    p.add_argument("--only", help="comma-separated experiments (fig10_eps, fig12_F, fig14_omega, fig17_basins, "
                   "sect42_variants)")
    p.add_argument("--variants", help="comma-separated model variants (default: all; see docs/reproduction.md)")
    p.add_argument("--report-only", action="store_true", help="write the report from the stores there are")
    p.add_argument("--workers", type=_positive, help="local cluster worker processes (default: all cores)")
    return p


def _split(text: str | None) -> set[str] | None:
    return {x.strip() for x in text.split(",") if x.strip()} if text else None


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        out = reproduce(args.level, data=args.data, out=args.out, workers=args.workers, only=_split(args.only),
                        variants=_split(args.variants), report_only=args.report_only,
                        say=lambda m: print(m, file=sys.stderr))
    except ValueError as err:
        print(f"paper: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\npaper: interrupted; finished studies are kept, the same command again resumes", file=sys.stderr)
        return 130
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
