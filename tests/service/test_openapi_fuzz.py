"""Schema fuzzing of the service's OpenAPI with schemathesis: no input may cause a 5xx."""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

schemathesis = pytest.importorskip("schemathesis")
from hypothesis import HealthCheck, settings  # noqa: E402
from starlette.testclient import TestClient  # noqa: E402

from service.app import create_app  # noqa: E402
from service.settings import Settings  # noqa: E402


def _app(tmp: Path):  # type: ignore[no-untyped-def]
    s = Settings(data_root=tmp, database_url=f"sqlite:///{tmp / 'registry.db'}", scheduler=None, workers=1,
                 max_running=1, api_token=None)
    return create_app(s, start_orchestrator=False)  # registry and validation only: no cluster


class _LifespanOnce:
    """The app, its ASGI lifespan answered here: schemathesis starts and ends the lifespan
    with every test, and each start spawned the render processes anew (~2 s of 28 tests'
    teardowns). The module runs the app's own lifespan once (`_app_lifespan`)."""

    def __init__(self, app) -> None:  # type: ignore[no-untyped-def]
        self.app = app

    async def __call__(self, scope, receive, send) -> None:  # type: ignore[no-untyped-def]
        if scope["type"] != "lifespan":
            return await self.app(scope, receive, send)
        while True:
            message = await receive()
            if message["type"] == "lifespan.startup":
                await send({"type": "lifespan.startup.complete"})
            elif message["type"] == "lifespan.shutdown":
                await send({"type": "lifespan.shutdown.complete"})
                return


APP = _app(Path(tempfile.mkdtemp(prefix="pgt-fuzz-")))
schema = schemathesis.openapi.from_asgi("/openapi.json", _LifespanOnce(APP))


@pytest.fixture(scope="module", autouse=True)
def _app_lifespan() -> Iterator[None]:
    with TestClient(APP):  # startup (the render processes) before the first test, shutdown after the last
        yield


@schema.parametrize()
@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_errors(case):
    response = case.call()
    assert response.status_code < 500, (case.method, case.path, response.status_code, response.text[:500])
