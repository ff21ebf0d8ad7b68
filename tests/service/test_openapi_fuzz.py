"""Schema fuzzing of the service's OpenAPI with schemathesis: no input may cause a 5xx."""

from __future__ import annotations

import pytest

schemathesis = pytest.importorskip("schemathesis")
from hypothesis import HealthCheck, settings  # noqa: E402

from service.app import create_app  # noqa: E402
from service.settings import Settings  # noqa: E402


def _app(tmp):
    s = Settings(data_root=tmp, database_url=f"sqlite:///{tmp / 'registry.db'}", scheduler=None, workers=1,
                 max_running=1, api_token=None)
    return create_app(s, start_orchestrator=False)  # registry and validation only: no cluster


import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

APP = _app(Path(tempfile.mkdtemp(prefix="pgt-fuzz-")))
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


@schema.parametrize()
@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_errors(case):
    response = case.call()
    assert response.status_code < 500, (case.method, case.path, response.status_code, response.text[:500])
