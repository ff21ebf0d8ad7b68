"""Load isolation (issue 10, item 5): bench/load.py on a real service, short and bounded.
Status must keep answering, without errors, while PNGs render; the ratio to idle is
printed (it depends on the machine), the absolute bound is asserted."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_status_stays_fast_under_png_load():
    out = subprocess.run([sys.executable, "bench/load.py", "--concurrency", "8", "--requests", "60", "--seconds", "30",
                          "--idle", "100"], cwd=ROOT, capture_output=True, text=True, timeout=400)
    print(out.stdout)
    assert out.returncode == 0, out.stdout + out.stderr
    p99 = float(re.search(r"status under load: .*p99\s+([\d.]+) ms", out.stdout).group(1))
    assert p99 < 1000, out.stdout
