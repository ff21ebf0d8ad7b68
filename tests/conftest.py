"""Fixtures shared by the tests of every layer (tests/physics, study, service, ops).

The modules beside this file (reference.py: the independent scipy model; linear.py;
helpers.py; procs.py: real processes) are imported by name: pyproject.toml puts tests/ (and
the checkout, for paper/) on the path."""

from __future__ import annotations

import copy
from collections.abc import Iterator

import pytest

from helpers import SMALL_SPEC
from procs import Service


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
