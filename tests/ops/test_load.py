"""Load isolation: bench/load.py on a real service, short and bounded. Status must keep
answering, without errors, while clients draw distinct PNGs and while they poll one cached
PNG (and revalidate it: 304s), on the status listener (PGT_STATUS_PORT). The goal the bench
states is asserted: status p99 under each load within 10x of its idle p99 on the listener
(docs/performance.md has the runs), and an absolute bound that catches a hang."""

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
    assert len(ratios) == 3 and max(ratios) <= 10, out.stdout
