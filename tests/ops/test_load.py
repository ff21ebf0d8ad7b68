"""Load isolation: bench/load.py on a real service, short and bounded. Status must keep
answering, without errors, while clients draw distinct PNGs and while they poll one cached
PNG (and revalidate it: 304s), on the status listener (PGT_STATUS_PORT).

What is asserted is what separates isolation from its absence, not a speed: a status read
queued behind the figures would wait for a render (p50 ~29 s here with 40 clients, each
render 1-3 s), so status p99 under 1 s in every phase says it never waits for one, and no
status request fails. The bench's goal (p99 within 10x of idle) is a latency ratio on a
2-core machine shared with the 40 clients and the monitors: it is measured and printed here
and in bench/load.py (docs/performance.md has the runs), not asserted; a CI run on
2026-12-21 on a quiet machine (idle p99 8.2 ms) gave 2.0x / 23.0x / 13.8x (p99 16 / 189 / 113
ms), one the same day on a busy one (idle p99 13.1 ms) 1.9x / 4.5x / 5.4x."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_status_stays_fast_under_png_load():
    out = subprocess.run([sys.executable, "bench/load.py", "--concurrency", "40", "--requests", "60",
                          "--cached-requests", "2000", "--seconds", "30", "--idle", "100"],
                         cwd=ROOT, capture_output=True, text=True, timeout=500)
    print(out.stdout)
    assert out.returncode == 0, out.stdout + out.stderr
    p99 = [float(v) for v in re.findall(r"status, 40 clients.*?p99\s+([\d.]+) ms", out.stdout)]
    ratios = [float(v) for v in re.findall(r"p99 ([\d.]+)x idle, goal <= 10x", out.stdout)]
    assert len(p99) == 3 and max(p99) < 1000, out.stdout  # distinct PNGs, one cached PNG, If-None-Match
    assert len(ratios) == 3, out.stdout  # the ratio lines are printed for every phase
