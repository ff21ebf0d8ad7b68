"""Stores that verify themselves: every marker records the chunks its block wrote (size and
CRC-32); resume and `pgt verify` find deleted, truncated and corrupted chunks, empty and
stray markers and a deleted progress directory, and recompute exactly what is damaged."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from worker import queries
from worker.run.campaign import run_study
from worker.store import StudyStore

from helpers import direct

ROOT = Path(__file__).resolve().parents[2]
SPEC = {
    "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
    "scan": {"name": "omega", "values": [4.4, 4.3, 4.2]},
    "grid": {"x": {"coord": "x_s", "num": 4}, "y": {"coord": "v_s", "num": 4}},
    "integration": {"n_transient": 60, "n_record": 16, "steps_per_period": 128},
    "store": {"chunk_scan": 1, "chunk_x": 2, "chunk_y": 4},
}


def pgt(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "service.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)


def assert_direct(url: str) -> None:
    ds = queries.open_study(url)
    for k in range(3):
        np.testing.assert_array_equal(ds.poincare.values[k].reshape(16, 16, 2), direct(SPEC, k).poincare[:, :, [0, 3]])
        np.testing.assert_array_equal(ds.dsr.values[k].ravel(), direct(SPEC, k).dsr)


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_damage_is_found_by_verify_and_repaired(tmp_path):
    url = str(tmp_path / "s.zarr")
    run_study(url, SPEC, n_workers=1)
    store = StudyStore(url)
    assert store.verify().clean and store.verify().ok == 6
    root = Path(url)
    (root / "poincare/c/0/0/0/0/0").unlink()  # deleted, marker kept: would resume to NaN cells
    dsr = root / "dsr/c/1/1/0"
    dsr.write_bytes(dsr.read_bytes()[:-7])  # truncated
    period = root / "lyapunov/c/2/0/0"
    data = bytearray(period.read_bytes())
    data[-1] ^= 0xFF  # same size, flipped bits: only the checksum sees it
    period.write_bytes(bytes(data))
    (root / "progress/2.1.0").write_text("")  # an empty marker
    (root / "progress/7.7.7").write_text(json.dumps({"block": [7, 7, 7], "cells": 10**6}))  # stray
    (root / "progress/junk").write_text("{}")
    cells = sum(i["cells"] for i in store.block_info())
    assert cells == 5 * 8  # neither the empty nor the stray marker counts
    shallow = store.verify(deep=False)
    assert set(shallow.damaged) == {(0, 0, 0), (1, 1, 0)}  # sizes: the bit flip needs the checksum
    out = pgt("verify", url)
    assert out.returncode == 1, out.stderr
    assert "3 damaged" in out.stdout and "stray" in out.stdout and len(out.stderr.strip().splitlines()) == 1
    out = pgt("verify", "--repair", "--workers", "1", url)
    assert out.returncode == 0, out.stderr
    assert store.verify().clean and store.verify().ok == 6
    assert_direct(url)


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_resume_recomputes_missing_chunks_and_survives_a_deleted_progress_directory(tmp_path):
    url = str(tmp_path / "s.zarr")
    run_study(url, SPEC, n_workers=1)
    root = Path(url)
    (root / "final_state/c/1/0/0/0").unlink()
    run_study(url, resume=True, n_workers=1)  # the shallow check on resume finds the missing chunk
    assert_direct(url)
    assert (root / "final_state/c/1/0/0/0").exists()
    shutil.rmtree(root / "progress")
    out = pgt("run", "--resume", "--store", url, "--workers", "1")
    assert out.returncode == 0, out.stderr
    assert StudyStore(url).verify().ok == 6
    assert_direct(url)


def flip_bit(path: Path, at: float = 0.5) -> None:
    data = bytearray(path.read_bytes())
    data[int(len(data) * at)] ^= 0x10
    path.write_bytes(bytes(data))


@pytest.mark.slow  # a deleted block repaired in the store itself, 23-40 s
def test_a_finished_study_accounts_for_every_block_and_checksums_its_labels_and_tables(tmp_path):
    """A block whose chunks and marker are gone, one flipped bit in a label chunk
    and one in attractor_fraction were all 'clean'; now each is damage and the repair puts
    the study back exactly as it was."""
    url = str(tmp_path / "s.zarr")
    run_study(url, SPEC, n_workers=1)
    store = StudyStore(url)
    report = store.verify()
    assert report.clean and report.sealed and report.ok == 6
    before = queries.open_study(url)[["label", "dsr", "attractor_fraction", "poincare"]].load()
    root = Path(url)
    (root / "progress/1.0.0").unlink()  # the block and its marker deleted: 8 cells NaN in a done study
    for var in ("poincare", "dsr", "motion", "period", "final_state"):
        for chunk in (root / var / "c" / "1" / "0" / "0").rglob("*") if (root / var / "c" / "1" / "0" / "0").is_dir() \
                else [root / var / "c" / "1" / "0" / "0"]:
            if chunk.is_file():
                chunk.unlink()
    flip_bit(root / "label/c/2/0/0")
    flip_bit(root / "attractor_fraction/c/0")
    report = store.verify()
    assert not report.clean
    assert report.missing == [(1, 0, 0)]
    assert {p.split(" ")[0] for p in report.postprocessed} == {"label/c/2/0/0", "attractor_fraction/c/0"}
    shallow = store.verify(deep=False)  # sizes: the missing block is seen without reading a chunk
    assert shallow.missing == [(1, 0, 0)] and not shallow.clean
    out = pgt("verify", url)
    assert out.returncode == 1 and "1 missing from a finished study" in out.stdout, out.stdout + out.stderr
    assert "2 damaged labels/tables" in out.stdout
    out = pgt("verify", "--repair", "--workers", "1", url)
    assert out.returncode == 0, out.stderr
    report = store.verify()
    assert report.clean and report.sealed and report.ok == 6
    after = queries.open_study(url)[["label", "dsr", "attractor_fraction", "poincare"]].load()
    for name in before.data_vars:
        np.testing.assert_array_equal(after[name].values, before[name].values, err_msg=name)
    assert_direct(url)


@pytest.mark.slow  # 22 s; the same damage repaired through the service's resume stays in make test
# (tests/ops/test_overnight.py, "root zarr.json truncated")
def test_a_truncated_root_metadata_is_reported_and_rebuilt_from_the_spec(tmp_path):
    url = str(tmp_path / "s.zarr")
    run_study(url, SPEC, n_workers=1)
    before = queries.open_study(url)[["label", "dsr"]].load()
    meta = Path(url) / "zarr.json"
    meta.write_bytes(meta.read_bytes()[:100])
    out = pgt("verify", url)
    assert out.returncode == 1 and "root metadata" in out.stdout and "--spec" in out.stderr, out.stdout + out.stderr
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(SPEC))
    out = pgt("verify", "--repair", "--spec", str(spec_file), "--workers", "1", url)
    assert out.returncode == 0, out.stdout + out.stderr
    assert StudyStore(url).verify().clean
    after = queries.open_study(url)[["label", "dsr"]].load()
    np.testing.assert_array_equal(after.label.values, before.label.values)
    np.testing.assert_array_equal(after.dsr.values, before.dsr.values)
    assert queries.open_study(url).attrs["spec"]["scan"]["values"] == SPEC["scan"]["values"]
