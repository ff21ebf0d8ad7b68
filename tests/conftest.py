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

# what the test processes and the services they start import, byte-compiled in the idle
# moments of the kernels' compile (at the lowest priority): the first processes of the test
# phase, several at once, would each compile the same sources (the Makefile lets Python cache
# bytecode; the install does not byte-compile)
_IMPORTED_BY_THE_TESTS = ("service.app", "service.cli", "service.__main__", "api.client", "worker.run.blocks",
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
    of the run slower (docs/performance.md)."""
    config = session.config
    if _is_xdist_worker(config) or config.option.collectonly or not config.getoption("numprocesses", None):
        return
    root = Path(__file__).resolve().parents[1]
    # both cores, each compiling what the other does not (worker/run/warmup.py, --part)
    env = {**os.environ, "PYTHONPATH": str(root)}
    imports = "import importlib\nfor m in %r:\n    try: importlib.import_module(m)\n    except Exception: pass" % (
        _IMPORTED_BY_THE_TESTS,)
    byte_compile = subprocess.Popen([sys.executable, "-c", imports], cwd=root, env=env, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL, preexec_fn=lambda: os.nice(19))
    with tempfile.TemporaryDirectory() as tmp:
        signal = Path(tmp) / "cell-stages-compiled"
        parts = [subprocess.Popen([sys.executable, "-m", "worker.run.warmup", "--part", part, flag, str(signal)],
                                  cwd=root, stdout=subprocess.DEVNULL, env=env)
                 for part, flag in (("cells", "--signal"), ("lanes", "--after"))]
        failed = [part.args for part in parts if part.wait() != 0]
    byte_compile.wait()  # an import that failed is the tests' to report
    if failed:
        raise pytest.UsageError(f"compiling the kernels failed: {failed}")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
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
