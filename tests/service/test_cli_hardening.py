"""`pgt`'s smaller faults of issue 30 (item 6): a relative store sent to a scheduler, a token
with a line break, an omega whose period overflows."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from service.cli.local import local_location

from helpers import SMALL_SPEC
from procs import ROOT, Scheduler, kill

HOSTILE = ROOT / "tests" / "data" / "hostile"


def pgt(*args: str, cwd: Path = ROOT, env: dict | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "service.cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})})


@pytest.mark.parametrize("how", ["option", "environment"])
def test_a_token_with_a_line_break_is_a_usage_error_not_an_unreachable_service(how):
    token = "0123456789abcdef\n"  # as `$(cat token-file)` would not, but `PGT_API_TOKEN=$(< file)`-less reads do
    args = ["status", "abc", "--url", "http://127.0.0.1:9", "--retries", "0"]
    out = pgt(*args, "--token", token) if how == "option" else pgt(*args, env={"PGT_API_TOKEN": token})
    assert out.returncode == 2, (out.returncode, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "line break" in lines[0] and "unreachable" not in lines[0], out.stderr
    assert "0123456789abcdef" not in out.stderr  # never echoed


def test_an_omega_that_overflows_its_period_names_the_bound_not_nan(tmp_path):
    out = pgt("run", str(HOSTILE / "omega_underflow.yaml"), "--store", str(tmp_path / "s.zarr"))
    assert out.returncode == 2, out.stderr
    line = out.stderr.strip()
    assert "omega = 1e-308" in line and "omega >= 9.04e-15" in line and "nan" not in line, line
    assert not (tmp_path / "s.zarr").exists()


def test_a_relative_store_is_made_absolute_before_it_leaves_this_process(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert local_location("studies/s.zarr") == str(tmp_path / "studies" / "s.zarr")
    assert local_location("s3://bucket/s.zarr") == "s3://bucket/s.zarr"
    assert local_location("/abs/s.zarr") == "/abs/s.zarr"


@pytest.mark.slow
def test_verify_repair_of_a_relative_store_on_a_scheduler_repairs_it_here(tmp_path):
    """Issue 30: `pgt verify --repair s.zarr --scheduler X` from the store's folder sent
    "s.zarr" to the worker, which looked for it in its own working directory. The worker
    here runs in the checkout, pgt in the store's folder."""
    import yaml

    from worker.run.campaign import run_study
    from worker.store import StudyStore

    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(SMALL_SPEC))
    sched = Scheduler().start()
    worker = sched.worker()
    try:
        run_study(str(tmp_path / "s.zarr"), SMALL_SPEC, scheduler=sched.address)
        shutil.rmtree(tmp_path / "s.zarr" / "dsr" / "c" / "1")  # block 1.x.x damaged
        assert not StudyStore(str(tmp_path / "s.zarr")).verify().clean
        out = pgt("verify", "--repair", "s.zarr", "--scheduler", sched.address, cwd=tmp_path, timeout=300)
        assert out.returncode == 0, out.stderr[-2000:]
        assert not (ROOT / "s.zarr").exists()  # nothing written where the worker runs
        report = StudyStore(str(tmp_path / "s.zarr")).verify()
        assert report.clean and report.sealed and report.ok == 6
    finally:
        kill(worker)
        kill(sched.proc)
