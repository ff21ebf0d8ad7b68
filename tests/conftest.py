"""Fixtures shared by the tests of every layer (tests/physics, study, service, ops).

The modules beside this file (reference.py: the independent scipy model; linear.py;
helpers.py; procs.py: real processes) are imported by name: pyproject.toml puts tests/ (and
the checkout, for paper/) on the path."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import tempfile
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest

from helpers import SMALL_SPEC
from procs import Service

# Fault drills and restarts with real processes that each take 30 s to 3 min (measured,
# --durations, 2-core machine): they run in `make test-slow` (CI runs both targets), to keep
# `make test` on a fresh clone near 8 minutes (README has the measured time). Tests marked
# @pytest.mark.slow where they are defined join them.
SLOW = {
    "tests/service/test_service.py::test_restart_mid_study_resumes_with_identical_results",
    "tests/service/test_service.py::test_two_studies_run_at_once_and_both_complete",
    "tests/study/test_store_verify.py::test_resume_recomputes_missing_chunks_and_survives_a_deleted_progress_directory",
    "tests/study/test_store_verify.py::test_damage_is_found_by_verify_and_repaired",
    "tests/study/test_campaign.py::test_resume_after_killing_the_client_process",
    "tests/study/test_campaign.py::test_a_killed_worker_loses_nothing",
    "tests/ops/test_drills.py::test_two_services_share_one_registry_and_take_over_only_expired_leases",
    "tests/ops/test_drills.py::test_sigterm_drains_requeues_and_the_next_start_resumes",
    "tests/ops/test_drills.py::test_cancel_stops_a_long_running_block_within_seconds_and_disturbs_nobody",
    "tests/ops/test_drills.py::test_scheduler_outage_interrupts_reconnects_and_resumes[3]",
    "tests/ops/test_drills.py::test_database_outage_gives_503_and_the_study_continues",
    "tests/ops/test_drills.py::test_failed_study_resumes_through_the_api_and_a_damaged_store_is_409_then_repaired",
    "tests/ops/test_drills.py::test_pgt_prints_one_line_and_exits_nonzero_on_every_bad_input",
    "tests/ops/test_s3.py::test_service_on_s3_survives_a_killed_worker_and_serves_the_local_results",
    # the two flipped bits through the service's resume (a study each, ~10 s; the HTTP resume
    # stays in make test with the other two damages there), and in the store itself with a
    # deleted block (23-40 s): flipped bits are found and repaired in make test-slow only
    "tests/ops/test_overnight.py::test_resume_repairs_what_verify_flags[a bit of a label chunk]",
    "tests/ops/test_overnight.py::test_resume_repairs_what_verify_flags[a bit of attractor_fraction]",
    "tests/study/test_store_verify.py::test_a_finished_study_accounts_for_every_block_and_checksums_its_labels_and_tables",
    # the contrast to the fourth order with event location (16 s of fixed steps, 3.5 s that
    # one): without it the order collapses; test_event_location_keeps_fourth_order stays
    "tests/physics/test_convergence.py::test_without_event_location_the_order_collapses",
    # fault and load drills of 21-47 s each (--durations on a fresh clone, 2026-12-18): a
    # scheduler killed under /ready, a long trajectory under status polls, a cancel resumed
    # through the CLI, the processes a service leaves, a format-3 store migrated
    # (test_store_verify's rebuild from the spec stays in the default suite)
    "tests/ops/test_overnight.py::test_ready_never_500_while_the_scheduler_dies",
    "tests/ops/test_overnight.py::test_a_long_trajectory_is_decimated_and_status_keeps_answering",
    "tests/ops/test_drills.py::test_cancelled_study_resumes_through_the_cli",
    "tests/service/test_service.py::test_the_processes_the_service_starts_end_with_it",
    "tests/study/test_campaign.py::test_the_store_is_in_the_studys_names_and_a_format_3_store_migrates",
    # the RK4 lane loop compiled afresh for its assembly (23 s of LLVM, Numba keeps no assembly
    # of cached code): a property of the kernel's source and of the LLVM version, which a
    # change to either is checked against in CI
    "tests/physics/test_lockstep.py::test_the_lane_loop_is_vector_code",
    # the same property of the inliner's fix (pgtcore/_kernel/inlining.py): two processes that
    # compile an inlined nest without the cache, 11 s
    "tests/physics/test_kernel_cache.py::test_the_inliner_without_copies_gives_the_same_llvm_ir",
    # a drill of 20-23 s (the registry's write lock held past a study's lease): a fresh clone's
    # make test measured 467-500 s with it, the 8 minutes at the edge
    "tests/ops/test_overnight.py::test_status_says_stale_while_the_registry_cannot_be_written",
}

# what the test processes and the services they start import, byte-compiled in the idle
# moments of the kernels' compile (at the lowest priority): the first processes of the test
# phase, several at once, would each compile the same sources (the Makefile lets Python cache
# bytecode; the install does not byte-compile)
_IMPORTED_BY_THE_TESTS = ("service.app", "service.cli", "service.__main__", "api.client", "worker.blocks",
                          "distributed.nanny", "matplotlib.pyplot", "schemathesis", "hypothesis", "selenium.webdriver",
                          "httpx", "yaml", "psutil", "moto", "nbclient")



def _is_xdist_worker(config: pytest.Config) -> bool:
    return hasattr(config, "workerinput")


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile the kernels once, before any test and before `make test`'s xdist workers start:
    otherwise each worker, and each Dask worker of each service a test starts, compiles the
    same kernels at once on a fresh clone (minutes each, on 2 cores). The xdist workers start
    after it: started during it (to collect in its idle moments, the tests waiting in
    pytest_runtestloop), a fresh clone's make test took 568-580 s against 409 s, every test
    of the run slower (README)."""
    config = session.config
    if _is_xdist_worker(config) or config.option.collectonly or not config.getoption("numprocesses", None):
        return
    root = Path(__file__).resolve().parents[1]
    # both cores, each compiling what the other does not (worker/warmup.py, --part)
    env = {**os.environ, "PYTHONPATH": str(root)}
    imports = "import importlib\nfor m in %r:\n    try: importlib.import_module(m)\n    except Exception: pass" % (
        _IMPORTED_BY_THE_TESTS,)
    byte_compile = subprocess.Popen([sys.executable, "-c", imports], cwd=root, env=env, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL, preexec_fn=lambda: os.nice(19))
    with tempfile.TemporaryDirectory() as tmp:
        signal = Path(tmp) / "cell-stages-compiled"
        parts = [subprocess.Popen([sys.executable, "-m", "worker.warmup", "--part", part, flag, str(signal)],
                                  cwd=root, stdout=subprocess.DEVNULL, env=env)
                 for part, flag in (("cells", "--signal"), ("lanes", "--after"))]
        failed = [part.args for part in parts if part.wait() != 0]
    byte_compile.wait()  # an import that failed is the tests' to report
    if failed:
        raise pytest.UsageError(f"compiling the kernels failed: {failed}")


@pytest.hookimpl(tryfirst=True)  # before `-m 'not slow'` deselects by marker
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.nodeid in SLOW:
            item.add_marker(pytest.mark.slow)
    # schemathesis gives every operation's test one node id; pytest-xdist schedules by node id
    # and would run one of them and drop the rest without a word
    seen = Counter(item.nodeid for item in items)
    for item in items:
        if seen[item.nodeid] > 1 and item.parent is not None:
            item._id = item.parent.id.child(item.name)  # as pytest names a node it builds itself
    twice = [nodeid for nodeid, count in Counter(item.nodeid for item in items).items() if count > 1]
    if twice:
        raise pytest.UsageError(f"tests with the same node id would be dropped by pytest-xdist: {twice}")


@pytest.fixture
def small_spec() -> dict:
    """A fresh copy of helpers.SMALL_SPEC, the small study, to change at will."""
    return copy.deepcopy(SMALL_SPEC)


@pytest.fixture(scope="module")
def service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    """A running service (uvicorn, a LocalCluster of 2 workers, SQLite, its own data folder)
    for the module's tests; a module that needs other settings defines its own `service`."""
    svc = Service(tmp_path_factory.mktemp("svc")).start()
    yield svc
    svc.stop()
