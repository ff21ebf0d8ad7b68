"""The researcher's front end against a real service (uvicorn, LocalCluster, SQLite, Zarr):
the client rides out a service that is still starting and a full render queue, never
repeats a refused request; its data come in the study's own names and survive NetCDF;
`pgt` drives the service from a shell; the example notebook runs."""

from __future__ import annotations

import dataclasses
import io
import os
import subprocess
import sys
import threading
from pathlib import Path

import httpx
import numpy as np
import pytest
import xarray as xr
import yaml

from api.client import Client, ServiceError
from api.spec import SCAN_ALIASES, load_spec
from service import cli

from procs import ROOT, Service, free_port, spawn
from test_map_http import SPEC as MAP_HTTP_SPEC

EXAMPLE = ROOT / "examples" / "basin_and_bifurcation.yaml"
EXAMPLE_KEY = "example-basin-and-bifurcation"  # the notebook's key: it finds this study done
# The client's tests need the example's names, grid and a scan through omega = 4.2, not all
# of its 384 cells: three of its six mesh frequencies (192 cells, half the compute of a
# module fixture on 2 cores); the notebook test submits the example itself (make test-slow)
SCAN = [4.3, 4.2, 4.1]
CELLS = len(SCAN) * 8 * 8
KEY = "client-tests"
PNG = b"\x89PNG"


def _client_spec() -> dict:
    spec = yaml.safe_load(EXAMPLE.read_text())
    spec["scan"] = {"name": "omega", "values": SCAN}
    return spec


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    # one render process and one waiting render: concurrent figures get 503 + Retry-After
    svc = Service(tmp_path_factory.mktemp("client"), env={"PGT_PLOT_PROCESSES": "1", "PGT_PLOT_QUEUE": "1"})
    svc.proc = spawn([sys.executable, "-m", "service", "--port", str(svc.port)], svc.env, svc.log)
    yield svc  # not waited for: the first client call has to ride out the start
    svc.stop()


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "client.yaml"
    path.write_text(yaml.safe_dump(_client_spec()))
    return path


@pytest.fixture(scope="module")
def study(service, spec_file):
    """The client study (the example at three frequencies), submitted while the service is
    still starting."""
    c = Client(service.url, retries=60, backoff=0.25, max_backoff=1.0)
    sid = c.submit(load_spec(spec_file), key=KEY)
    retried_at_start = c.retried
    final = c.wait(sid, timeout=240, progress=False)
    assert final["state"] == "done", final
    return sid, retried_at_start


def test_submit_rides_out_a_starting_service_and_stays_one_study(service, study, spec_file):
    sid, retried = study
    assert retried >= 1  # connection refused while the service imported and bound its port
    c = Client(service.url)
    assert [s["id"] for s in c.list()] == [sid]  # the retried POST created one study (its Idempotency-Key)
    assert c.submit(load_spec(spec_file), key=KEY) == sid


def test_refused_requests_are_not_repeated(service, study):
    sid, _ = study
    c = Client(service.url, backoff=0.01)
    with pytest.raises(ServiceError) as err:
        c.basin(sid, 9.0)
    assert err.value.status == 422 and err.value.detail[0]["loc"] == ["query", "value"]
    with pytest.raises(ServiceError) as err:
        c.cancel(sid)  # done: 409
    assert err.value.status == 409
    with pytest.raises(ServiceError) as err:
        c.status("nope")
    assert err.value.status == 404 and c.retried == 0
    dead = Client(f"http://127.0.0.1:{free_port()}", retries=2, backoff=0.01)
    with pytest.raises(ConnectionError):
        dead.list()
    assert dead.retried == 2  # bounded
    assert dead.delay(0) == 0.01 and dead.delay(10) == 10.0 and dead.delay(0, "3") == 3.0  # cap and Retry-After


def test_wait_shows_progress_with_or_without_tqdm(service, study, monkeypatch, capsys):
    sid, _ = study
    c = Client(service.url)
    assert c.wait(sid)["state"] == "done"
    assert f"{CELLS}/{CELLS}" in capsys.readouterr().err  # tqdm's bar (text here; a widget in notebooks)
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)  # an environment without tqdm
    assert c.wait(sid)["state"] == "done"
    assert capsys.readouterr().err.strip().startswith(f"done 100.0% {CELLS}/{CELLS} cells")


def test_data_in_the_studys_names_and_netcdf_round_trip(service, study, tmp_path):
    sid, _ = study
    c = Client(service.url)
    ds = c.open(sid)
    assert ds.label.dims == ("omega", "x_s1", "v_s1") and ds.poincare.dims == ("omega", "x_s1", "v_s1", "record",
                                                                             "coord")
    assert ds.x_s1.attrs["units"].startswith("dimensionless") and ds.omega.attrs["long_name"] == "omega"
    assert list(ds.state.values[:2]) == ["x_s1", "x_s2"] and ds.attractor_omega.dims == ("attractor",)
    assert "spec_json" in ds.attrs and ds.motion.attrs["flag_meanings"].split()[0] == "not_computed"
    basin = c.basin(sid, 4.2)  # the service's selection: same names, coordinates, values and units
    view = ds.label.sel(omega=4.2).load()
    assert basin.dims == ("x_s1", "v_s1") and float(basin.omega) == 4.2
    xr.testing.assert_equal(basin, view)
    assert {k: str(v) for k, v in view.attrs.items()}.items() <= {k: str(v) for k, v in basin.attrs.items()}.items()
    assert basin.x_s1.attrs == view.x_s1.attrs
    bif = c.bifurcation(sid, x=0.4, y=0.4)
    assert bif.dims == ("omega", "record") and float(bif.x_s1) == pytest.approx(3 / 7)
    xr.testing.assert_equal(bif, ds.poincare.sel(coord="x_s1").sel(x_s1=0.4, v_s1=0.4, method="nearest").load())
    assert c.dsr(sid).dsr.dims == ("branch", "omega")
    # the whole study as NetCDF, back with xarray: every variable with its dims, type and
    # attributes; the values of one of each kind (reading all of them over HTTP costs seconds)
    nc = c.export(sid, path=tmp_path / "study.nc")
    assert set(nc.variables) == set(ds.variables)
    for name in ds.variables:
        kind = {"T": "U"}.get(ds[name].dtype.kind, ds[name].dtype.kind)  # numpy's StringDType comes back as str
        assert ds[name].dims == nc[name].dims and kind == nc[name].dtype.kind, name
        assert {k: str(v) for k, v in ds[name].attrs.items()} == {k: str(v) for k, v in nc[name].attrs.items()}, name
    kinds = ["poincare", "label", "captured", "mesh", "attractor_points", "attractor_omega", "event_kind", "state"]
    for name in kinds:
        np.testing.assert_array_equal(ds[name].values, nc[name].values, err_msg=name)
    assert {k: str(v) for k, v in nc.attrs.items()} == {k: str(v) for k, v in ds.attrs.items()}
    assert load_spec(nc.attrs["spec_json"]) == load_spec(_client_spec())
    ds[kinds].to_netcdf(tmp_path / "opened.nc")  # the lazy view over HTTP writes as it is, attrs included
    xr.testing.assert_identical(xr.open_dataset(tmp_path / "opened.nc").load(), nc[kinds])
    part = c.export(sid, table="events", variables=["event_kind"])
    assert list(part.data_vars) == ["event_kind"] and "event_omega" in part.coords
    csv = c.export(sid, "csv")
    assert {"omega", "label", "branch", "motion", "fraction"} <= set(csv.columns)
    assert c.export(sid, "csv", table="events", as_text=True).startswith("scan,")
    for query, field in (({"format": "csv", "table": "dataset"}, "table"), ({"format": "netcdf", "variables": "nope"},
                                                                             "variables")):
        r = httpx.get(f"{service.url}/studies/{sid}/export", params=query)
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", field]


def test_no_scannable_name_collides_with_a_stored_name():
    """The view names the scan dimension after the parameter and the grid axes after state
    coordinates: none of them may already name a variable or dimension of a store."""
    import pgtcore
    from worker.store import CELL_VARIABLES

    taken = set(CELL_VARIABLES) | {"scan", "x", "y", "record", "coord", "state", "mesh", "multiplier", "section",
                                   "section_field", "attractor", "point", "event", "branch"}
    scannable = {f.name for f in dataclasses.fields(pgtcore.Params)} | set(SCAN_ALIASES)
    axes = {f"{c}1" for c in ("x_s", "v_s", "x_r", "v_r")}
    assert not (scannable | axes) & taken


def _pgt(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "service.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, env={**os.environ, **(env or {})})


def test_pgt_drives_the_service(service, study, spec_file, tmp_path, capsys):
    sid, _ = study
    # in a shell: the URL from the environment, the id on stdout, the file's path on stdout
    r = _pgt("submit", str(spec_file), "--key", KEY, "--wait", env={"PGT_URL": service.url})
    assert r.returncode == 0 and r.stdout.strip() == sid, r.stderr
    out = tmp_path / "study.nc"
    r = _pgt("fetch", sid, "--out", str(out), "--url", service.url)
    assert r.returncode == 0 and r.stdout.strip() == str(out), r.stderr
    assert xr.open_dataset(out).label.dims == ("omega", "x_s1", "v_s1")
    # the same entry point in this process (no interpreter start per command)
    assert cli.main(["status", sid, "--url", service.url]) == 0
    assert capsys.readouterr().out.split()[:2] == [sid, "done"]
    assert cli.main(["fetch", sid, "--what", "basin", "--value", "4.2", "--out", str(tmp_path / "b.svg"),
                     "--url", service.url]) == 0
    assert (tmp_path / "b.svg").read_text().lstrip().startswith("<?xml")
    # one line on stderr for every refusal; 2 for bad input, 3 for no service
    capsys.readouterr()
    for args, code in ((("status", "nope", "--url", service.url), 2),
                       (("fetch", sid, "--what", "dsr", "--out", "x.nc", "--url", service.url), 2),
                       (("cancel", sid, "--url", f"http://127.0.0.1:{free_port()}", "--retries", "0"), 3)):
        assert cli.main(list(args)) == code
        err = capsys.readouterr().err
        assert err.startswith("pgt: ") and err.count("\n") == 1, (args, err)


def test_busy_renderer_503_is_retried_after_its_retry_after(service, study, tmp_path):
    sid, _ = study
    clients = [Client(service.url, retries=40, max_backoff=0.2) for _ in range(4)]
    got: dict[int, bytes] = {}

    def draw(i: int) -> None:  # distinct dpi: no cached figure, every one is a render
        got[i] = clients[i].plot(sid, "basin", value=4.2, dpi=60 + 5 * i, path=tmp_path / f"b{i}.png")

    threads = [threading.Thread(target=draw, args=(i,)) for i in range(len(clients))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert sorted(got) == list(range(4)) and all(v[:4] == b"\x89PNG" for v in got.values())
    assert (tmp_path / "b0.png").read_bytes() == got[0]
    assert sum(c.retried for c in clients) >= 1  # the queue of one turned some away with 503


@pytest.mark.slow
def test_example_notebook_runs_against_the_service(service, study, monkeypatch):
    import nbclient
    import nbformat

    c = Client(service.url)  # the example whole, under the notebook's key: the notebook finds it done
    example = c.submit(load_spec(EXAMPLE), key=EXAMPLE_KEY)
    assert c.wait(example, timeout=240, progress=False)["state"] == "done"

    monkeypatch.setenv("PGT_URL", service.url)  # the kernel inherits it
    nb = nbformat.read(ROOT / "examples" / "basin_and_bifurcation.ipynb", as_version=4)
    nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                            resources={"metadata": {"path": str(ROOT / "examples")}}).execute()
    images = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs
              if "image/png" in o.get("data", {})]
    assert len(images) == 4  # basin and bifurcation from the data, then the service's two figures
    first = "".join(o.get("text", "") for o in nb.cells[1].outputs)
    assert "'done', 384" in str([o.get("data", {}).get("text/plain") for o in nb.cells[1].outputs]), first


def _fetched(sid: str, what: str, out: Path, service, *more: str) -> Path:
    """`pgt fetch` in this process; the path it printed is the file, and it is not empty."""
    assert cli.main(["fetch", sid, "--what", what, "--out", str(out), "--url", service.url, *more]) == 0
    assert out.stat().st_size > 0, what
    return out


def test_pgt_fetches_transient_chaos_and_basin_stability(service, study, tmp_path, capsys):
    """escape-rates (CSV, NetCDF survival curves, the figure), lifetime maps and basin
    stability: the results of one study that `pgt fetch` could not get before."""
    import pandas as pd

    sid, _ = study
    c = Client(service.url)
    rates = pd.read_csv(_fetched(sid, "escape-rates", tmp_path / "rates.csv", service))
    # the client's frame through CSV (no bound without an escape: None there, empty in the file)
    pd.testing.assert_frame_equal(rates, pd.read_csv(io.StringIO(c.escape_rates(sid).to_csv(index=False))))
    assert rates["omega"].tolist() == SCAN
    survival = xr.open_dataarray(_fetched(sid, "escape-rates", tmp_path / "survival.nc", service))
    assert survival.dims == ("omega", "survival_time")
    assert _fetched(sid, "escape-rates", tmp_path / "survival.png", service).read_bytes()[:4] == b"\x89PNG"
    life = xr.open_dataarray(_fetched(sid, "lifetime", tmp_path / "life.nc", service, "--value", "4.2"))
    xr.testing.assert_allclose(life.drop_vars(["captured", "omega"], errors="ignore"),
                               c.lifetime(sid, 4.2).drop_vars(["captured", "omega"], errors="ignore"))
    assert _fetched(sid, "lifetime", tmp_path / "life.svg", service, "--value", "4.2").read_text().lstrip() \
        .startswith("<?xml")
    stability = pd.read_csv(_fetched(sid, "basin-stability", tmp_path / "bs.csv", service))
    assert {"fraction", "fraction_err", "n"} <= set(stability.columns) and len(stability) >= len(SCAN)
    capsys.readouterr()
    # default names, and the mistakes a reader makes: one line on stderr, exit 2, no request
    assert cli.main(["fetch", sid, "--what", "lifetime", "--url", service.url]) == 2  # no --value
    assert cli.main(["fetch", sid, "--what", "basin-stability", "--out", "bs.png", "--url", service.url]) == 2
    assert cli.main(["fetch", sid, "--what", "compare", "--url", service.url]) == 2  # no --with
    assert cli.main(["fetch", sid, "--what", "basin", "--value", "4.2", "--view", "dsr", "--url", service.url]) == 2
    assert cli.main(["fetch", sid, "--what", "map", "--view", "nope", "--url", service.url]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 5 and all(line.startswith("pgt: ") for line in err), err
    assert "--value" in err[0] and "csv" in err[1] and "--with" in err[2] and "views" in err[4]


# a two-parameter study with its orbit continuation and a two-parameter curve
# (tests/service/test_map_http.py's, on one initial value): the map and continuation results
MAP_SPEC = {**MAP_HTTP_SPEC, "name": "map for pgt fetch",
            "grid": {"x": {"coord": "x_s", "start": 1.0, "stop": 1.0, "num": 1}, "y": MAP_HTTP_SPEC["grid"]["y"]},
            "store": {"chunk_scan": 4, "chunk_x": 1, "chunk_y": 1}}


@pytest.mark.slow  # two more studies: a map with its continuation, and a second omega scan to compare
def test_pgt_fetches_maps_continuation_and_comparisons(service, study, tmp_path):
    sid, _ = study
    c = Client(service.url)
    mid = c.submit(MAP_SPEC, key="fetch-map")
    other = c.submit({**_client_spec(), "name": "compare", "scan": {"name": "omega", "values": [4.2]}},
                     key="fetch-compare")
    for s in (mid, other):
        assert c.wait(s, timeout=600, progress=False)["state"] == "done"

    m = xr.open_dataset(_fetched(mid, "map", tmp_path / "map.nc", service))
    assert m.response.dims == ("omega", "eps", "x_s1", "v_s1")
    for view in ("response", "coexistence", "dsr"):
        assert _fetched(mid, "map", tmp_path / f"map-{view}.png", service, "--view", view).read_bytes()[:4] == PNG
    oc = xr.open_dataset(_fetched(mid, "orbit-continuation", tmp_path / "oc.nc", service))
    assert set(oc["branch_period"].values) == {1} and oc.sizes.get("curve", 0) >= 1
    for view in ("branches", "curves"):
        out = _fetched(mid, "orbit-continuation", tmp_path / f"oc-{view}.pdf", service, "--view", view)
        assert out.read_bytes()[:4] == b"%PDF"

    fractions = xr.open_dataset(_fetched(sid, "compare", tmp_path / "cmp.nc", service, "--with", other))
    assert set(fractions["study"].values) == {sid, other}
    assert _fetched(sid, "compare", tmp_path / "cmp-bif.png", service, "--with", other, "--view",
                    "bifurcation").read_bytes()[:4] == PNG
    diff = xr.open_dataset(_fetched(sid, "compare", tmp_path / "cmp-basin.nc", service, "--with", other, "--view",
                                    "basin", "--value", "4.2"))
    assert (diff["change"].values == 0).all()  # the same spec at 4.2: the same responses


def test_a_continuation_step_is_shown_point_by_point():
    """The continuation phase's running step (a branch's points as they come, what the worker
    reports live) in the status answer's schema and in the one line CLI, page and client show."""
    from api.client import phase_text
    from service.schemas import PhaseProgress
    from worker.run.activity import CONTINUATION, Activity

    activity = Activity(cells_total=4, labelling_steps=1, continuation=True)
    phase = activity.enter(CONTINUATION, total=3)
    phase.step = {"kind": "branch", "points": 37, "max_points": 200, "parameter": "eps", "value": 0.041234,
                  "start": 0.02, "bound": 0.1}
    st = {"state": "running", "phase": CONTINUATION, "progress": {"phase": activity.as_dict()["phases"][-1]}}
    assert PhaseProgress(**st["progress"]["phase"]).step.points == 37
    assert phase_text(st) == "continuation 0/3 steps, branch at eps 0.04123 (37/200 points)"
    activity.finish()
    assert "step" not in activity.as_dict()["phases"][-1]  # a finished phase has no running step
    st["progress"]["phase"] = activity.as_dict()["phases"][-1]
    assert phase_text(st) == "continuation 3/3 steps"
