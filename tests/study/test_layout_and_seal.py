"""A study interrupted while its store is laid out, and a finished study whose seal was
deleted: both are damage that `verify` names (rc != 0) and a resume repairs, ending
bit-identical to an uninterrupted run (issue 30, items 2 and 4)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zarr

from worker.run.campaign import connect, run_study
from worker.store import CHECKSUMS, CREATING, StudyStore
from worker.study import Study

from helpers import SMALL_SPEC

ROOT = Path(__file__).resolve().parents[2]


def pgt(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "service.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)


def assert_identical(a: str, b: str) -> None:
    """Every array of both stores, name for name and bit for bit (NaN where NaN)."""
    ga, gb = zarr.open_group(a, mode="r"), zarr.open_group(b, mode="r")
    names = sorted(k for k, _ in ga.arrays())
    assert names == sorted(k for k, _ in gb.arrays())
    for name in names:
        x, y = ga[name][...], gb[name][...]
        assert x.dtype == y.dtype and x.shape == y.shape, name
        if x.dtype.kind == "f":
            assert np.array_equal(x.view(f"u{x.dtype.itemsize}"), y.view(f"u{y.dtype.itemsize}")), name
        else:
            assert np.array_equal(x, y), name


@pytest.fixture(scope="module")
def cluster():
    with connect(None, 1) as client:
        yield client


@pytest.fixture(scope="module")
def reference(tmp_path_factory, cluster) -> str:
    """The study run once without interruption."""
    url = str(tmp_path_factory.mktemp("ref") / "ref.zarr")
    run_study(url, SMALL_SPEC, client=cluster)
    assert StudyStore(url).verify().clean
    return url


@pytest.mark.slow  # with the module's reference study, 16-28 s each and 54 s once (2 cores)
def test_a_partial_layout_is_damage_and_resume_completes_it(tmp_path, reference, cluster):
    """The store a SIGTERM at creation left on main: the root and some arrays, `dir` and most
    others missing, no progress/. Verify (API and CLI) names it; the resume lays out what is
    missing and computes every block, bit-identical to the uninterrupted run."""
    url = str(tmp_path / "partial.zarr")
    study = Study.from_spec(SMALL_SPEC)
    StudyStore(url).create(study)
    gone = ["dir", "bdir", "dsr_mesh", "sections", "steps", "label", "omega", "state"]
    for name in gone:
        shutil.rmtree(Path(url) / name)
    shutil.rmtree(Path(url) / "progress")
    store = StudyStore(url)
    assert store.missing_layout(study) == sorted(gone)
    report = store.verify()
    assert not report.clean and "layout is incomplete" in report.summary() and "dir" in report.summary()
    cli = pgt("verify", url)
    assert cli.returncode == 1 and "layout is incomplete" in cli.stdout, (cli.stdout, cli.stderr)
    run_study(url, resume=True, client=cluster)  # as `pgt run --resume` and the service's restart do
    assert store.verify().clean and store.verify().sealed
    assert_identical(url, reference)


@pytest.mark.slow  # with the module's reference study, 16-28 s each and 54 s once (2 cores)
def test_a_finished_study_without_its_seal_is_damage_and_resume_reseals_it(tmp_path, reference, cluster):
    """Issue 30's drill: the seal deleted with a block's chunk and marker (and a label bit
    flipped) gave rc 0 "23 blocks verified". Now verify names the missing seal and the
    missing block, whether or not a seal exists, and the resume ends bit-identical."""
    url = str(tmp_path / "s.zarr")
    shutil.copytree(reference, url)
    root = Path(url)
    (root / CHECKSUMS).unlink()
    (root / "progress/1.1.0").unlink()
    shutil.rmtree(root / "dsr/c/1/1")
    label = next((root / "label/c").rglob("*"))
    while label.is_dir():
        label = next(label.iterdir())
    data = bytearray(label.read_bytes())
    data[-1] ^= 0x01
    label.write_bytes(bytes(data))
    report = StudyStore(url).verify()
    assert not report.clean and report.missing == [(1, 1, 0)], report.summary()
    assert CHECKSUMS in report.summary()
    cli = pgt("verify", url)
    assert cli.returncode == 1, (cli.stdout, cli.stderr)
    assert CHECKSUMS in cli.stdout and "1 missing from a finished study (1.1.0)" in cli.stdout, cli.stdout
    StudyStore(url).verify(repair=True)
    run_study(url, resume=True, client=cluster)
    assert StudyStore(url).verify().clean and StudyStore(url).verify().sealed
    assert_identical(url, reference)


def test_an_unfinished_study_is_not_damage_but_says_what_is_left(tmp_path):
    url = str(tmp_path / "new.zarr")
    StudyStore(url).create(Study.from_spec(SMALL_SPEC))
    report = StudyStore(url).verify()
    assert report.clean and report.pending == 6 and "6 not computed yet" in report.summary()


_KILLED_AT_CREATION = """
import os, signal, sys
import worker.store as store
import worker.store.layout as layout  # where StudyStore._lay_out looks it up
real = layout._write_coordinates
def killed(root, study):
    real(root, study)
    os.kill(os.getpid(), signal.SIGKILL)  # mid-layout: arrays written, root attributes not
layout._write_coordinates = killed
from worker.study import Study
sys.path.insert(0, "tests")
from helpers import SMALL_SPEC
store.StudyStore(sys.argv[1]).create(Study.from_spec(SMALL_SPEC))
"""


@pytest.mark.slow  # with the module's reference study, 16-28 s each and 54 s once (2 cores)
def test_sigkill_at_creation_leaves_no_store_and_the_next_run_is_identical(tmp_path, reference, cluster):
    """A real process SIGKILLed in the middle of laying out a store: the store is laid out
    in a sibling folder and renamed into place, so nothing that looks like a study is left
    (the service then creates it anew, not resumes a partial one); the next creation removes
    the sibling and the study ends bit-identical."""
    url = str(tmp_path / "k.zarr")
    done = subprocess.run([sys.executable, "-c", _KILLED_AT_CREATION, url], cwd=ROOT, timeout=120)
    assert done.returncode == -signal.SIGKILL
    assert not os.path.exists(url) and not StudyStore(url).has_data()
    assert [p.name for p in tmp_path.iterdir() if CREATING in p.name]  # the half layout, beside it
    run_study(url, SMALL_SPEC, client=cluster)
    assert not [p.name for p in tmp_path.iterdir() if CREATING in p.name]
    assert StudyStore(url).verify().clean
    assert_identical(url, reference)
