"""Load isolation: bench/load.py on a real service, short and bounded. Status on the status
listener (PGT_STATUS_PORT, a process of its own) must stay within 10x of its idle p99 while
clients draw distinct PNGs, while they poll one cached PNG and while they revalidate it
(304s), the bench's stated goal, with no errors and under 1 s in every phase (a status read
queued behind the figures would wait for a render: p50 ~29 s here with 40 clients).

Each phase is bounded in seconds (idle 10 s, each cached phase 10 s) so that every p99 rests
on a few hundred samples: with 100 idle requests the idle p99 was their maximum, and 2,000
cached requests (3 s) gave ~120 samples, whose p99 is the second-worst. Before the listener
was a process (a thread of the service, sharing the main loop's GIL) a quiet CI machine gave
23.0x under the cached PNG (idle p99 8.2 ms, 188.7 ms); docs/performance.md has the runs."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MIN_SAMPLES = 200  # a p99 of at least 200 samples is no worse than their third-worst


@pytest.mark.slow
def test_status_stays_fast_under_png_load():
    out = subprocess.run([sys.executable, "bench/load.py", "--concurrency", "40", "--requests", "60",
                          "--cached-requests", "20000", "--cached-seconds", "10", "--seconds", "30",
                          "--idle-seconds", "10"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    print(out.stdout)
    assert out.returncode == 0, out.stdout + out.stderr
    # the status listener's lines: idle, then distinct PNGs, one cached PNG, If-None-Match
    listener = re.findall(r"^status(?: idle|, 40 clients).*?p99\s+([\d.]+) ms.*?\((\d+) requests", out.stdout, re.M)
    ratios = [float(v) for v in re.findall(r"p99 ([\d.]+)x idle, goal <= 10x", out.stdout)]
    assert len(listener) == 4 and len(ratios) == 3, out.stdout
    assert min(int(n) for _, n in listener) >= MIN_SAMPLES, out.stdout
    assert max(float(p99) for p99, _ in listener[1:]) < 1000, out.stdout
    assert max(ratios) <= 10, out.stdout  # the goal: status p99 under load within 10x of idle
