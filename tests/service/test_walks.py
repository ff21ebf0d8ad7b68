"""What one request costs the service, counted (not timed) in-process: how often a study's
spec is validated and its Study built, how often a scan value is resolved to an index and
how often the Zarr store is opened. The goal: a spec validated once at the edge and kept
typed per study; a request resolves its scan value once and opens the store once.

The counters wrap the real functions: every StudySpec validation (nested in a request
body too: the spec's own after-validator is counted), Study construction, worker.queries'
nearest_index for a scan value (the service resolves through it, so do the queries) and
xarray.open_zarr. The render pool runs on threads here, so that its work is counted too."""

from __future__ import annotations

import os
import types
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import xarray as xr
from starlette.testclient import TestClient

import inprocess
from api.spec import StudySpec
from service import deps, render
from service.app import create_app
from worker import queries
from worker.study import Study

SCAN_FIELDS = {"value", "scan"}


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    root = tmp_path_factory.mktemp("walks") / "root"
    root.mkdir()
    return root, inprocess.build(root, {"grid": inprocess.GRID})


@pytest.fixture
def client(built, monkeypatch, tmp_path):
    root, ids = built
    monkeypatch.setattr(render.Renderer, "_new_pool", lambda self: ThreadPoolExecutor(self._processes))
    app = create_app(inprocess.settings_for(inprocess.copy_root(root, tmp_path / "root")), start_orchestrator=False,
                     warm_kernels=False)
    with TestClient(app) as c:
        c.ids = ids
        yield c


@pytest.fixture
def counts(monkeypatch) -> Counter:
    """The counters, live while the test runs."""
    seen: Counter = Counter()
    # a spec's validation, wherever it happens (model_validate, load_spec, a body's field):
    # the after-validator pydantic calls for every StudySpec, its code swapped for one that counts
    after = StudySpec.__pydantic_decorators__.model_validators["_size"].func
    original = types.FunctionType(after.__code__, after.__globals__, after.__name__, after.__defaults__,
                                  after.__closure__)
    counting: dict = {}
    exec("def _size(self):\n    _WALK_COUNT()\n    return _WALK_ORIGINAL(self)\n", after.__globals__, counting)
    monkeypatch.setitem(after.__globals__, "_WALK_COUNT", lambda: seen.update(["spec validated"]))
    monkeypatch.setitem(after.__globals__, "_WALK_ORIGINAL", original)
    monkeypatch.setattr(after, "__code__", counting["_size"].__code__)

    init = Study.__init__

    def built_study(self, *args, **kwargs):
        seen["Study built"] += 1
        init(self, *args, **kwargs)
    monkeypatch.setattr(Study, "__init__", built_study)

    nearest = queries.nearest_index

    def resolved(values, value, field):
        if field in SCAN_FIELDS:
            seen["scan value resolved"] += 1
        return nearest(values, value, field)
    # the package's name (the service's) and each query module's own (worker/queries/ by concept)
    for module in (queries, queries.basins, queries.trajectories, queries.maps, queries.comparisons):
        monkeypatch.setattr(module, "nearest_index", resolved)

    open_zarr = xr.open_zarr

    def opened(*args, **kwargs):
        seen["store opened"] += 1
        return open_zarr(*args, **kwargs)
    monkeypatch.setattr(xr, "open_zarr", opened)
    return seen


def report(name: str, seen: Counter) -> dict:
    out = {k: seen.get(k, 0) for k in ("spec validated", "Study built", "scan value resolved", "store opened")}
    if os.environ.get("PGT_WALKS_PRINT"):
        print(f"\nWALK {name}: {out}")
    seen.clear()
    return out


def test_a_submission_validates_its_spec_once(client, counts):
    r = client.post("/studies", json={"spec": inprocess.GRID})
    assert r.status_code == 202
    assert report("submit", counts) == {"spec validated": 1, "Study built": 1, "scan value resolved": 0,
                                        "store opened": 0}
    sid = r.json()["id"]
    assert client.get(f"/studies/{sid}").status_code == 200  # the client's poll: the spec kept typed
    assert report("status after submit", counts)["spec validated"] == 0
    assert client.get(f"/studies/{sid}/basin", params={"value": 4.3}).status_code == 409  # no results yet
    assert report("a query of the new study", counts)["spec validated"] == 0


def test_a_basin_figure_and_a_trajectory_resolve_once_and_open_once(client, counts):
    sid = client.ids["grid"]
    deps.forget_record(sid)  # as in fresh processes: the spec not typed yet, here and in the render processes
    render._SPECS.clear()
    render._STUDIES.clear()
    walks = {}
    for name, path, params in (
            ("basin png", "basin", {"value": 4.3, "format": "png"}),
            ("basin json", "basin", {"value": 4.3}),
            ("trajectory json", "trajectory", {"value": 4.4, "x": 0, "y": 0, "periods": 2}),
            ("trajectory png", "trajectory", {"value": 4.4, "x": 0, "y": 0, "periods": 2, "format": "png"}),
            ("trajectory json again", "trajectory", {"value": 4.3, "x": 0, "y": 0, "periods": 2})):
        r = client.get(f"/studies/{sid}/{path}", params=params)
        assert r.status_code == 200, r.text
        walks[name] = report(name, counts)
    # the first request of a study validates its registry spec once in the API process (and
    # once in a render process that draws it); none after. A scan value is resolved once, by
    # the service (Asked.on_grid), which hands its index to worker.queries.basin; the store is
    # opened once (in the render process for a figure)
    resolved_once = {"spec validated": 0, "Study built": 0, "scan value resolved": 1, "store opened": 1}
    assert walks["basin png"] == {**resolved_once, "spec validated": 2}
    assert walks["basin json"] == resolved_once
    # a trajectory's cell is read by worker.queries.cell_trajectory with the scan index the
    # service resolved and the Study of the spec already typed (no stored spec validated
    # again): the service's Study (for the step limit) and the render process's are each
    # built once a process
    assert walks["trajectory json"] == {**resolved_once, "Study built": 2}
    assert walks["trajectory png"] == resolved_once
    assert walks["trajectory json again"] == resolved_once


def test_one_scan_value_parameter_everywhere_and_the_old_name_still_works(client):
    sid = client.ids["grid"]
    path = f"/studies/{sid}/trajectory"
    new = client.get(path, params={"value": 4.4, "x": 0, "y": 0, "periods": 2})
    old = client.get(path, params={"scan": 4.4, "x": 0, "y": 0, "periods": 2})
    assert new.status_code == old.status_code == 200 and new.content == old.content
    png = {"x": 0, "y": 0, "periods": 2, "format": "png"}
    assert client.get(path, params={"value": 4.4, **png}).content == client.get(path, params={"scan": 4.4, **png}).content
    off = {"x": 0, "y": 0, "periods": 2}
    assert client.get(path, params={"value": 9, **off}).json()["detail"][0]["loc"] == ["query", "value"]
    assert client.get(path, params={"scan": 9, **off}).json()["detail"][0]["loc"] == ["query", "scan"]
    both = client.get(path, params={"value": 4.4, "scan": 4.4, **off})
    assert both.status_code == 422 and both.json()["detail"][0]["loc"] == ["query", "scan"]
    neither = client.get(path, params=off)
    assert neither.status_code == 422 and neither.json()["detail"] == [
        {"loc": ["query", "value"], "msg": "Field required", "type": "missing"}]
    schema = client.get("/openapi.json").json()
    for route in ("basin", "lifetime", "samples", "attractors", "trajectory"):
        names = {p["name"]: p for p in schema["paths"][f"/studies/{{study_id}}/{route}"]["get"]["parameters"]}
        assert "value" in names, route
    assert names["scan"].get("deprecated") is True
