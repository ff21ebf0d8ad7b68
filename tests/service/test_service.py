"""The service end to end over real HTTP: uvicorn in its own process with its LocalCluster,
SQLite registry and data directory; the Python client; xarray over HTTP."""

from __future__ import annotations

import time

import httpx
import numpy as np
import pytest
import xarray as xr

from pgtcore.vocabulary import attractor_name
from worker import queries
from api.client import Client, ServiceError

from helpers import SMALL_SPEC, direct
from procs import Service, wait_for


SPEC = SMALL_SPEC


def test_submit_complete_query_and_open_over_http(service):
    client = Client(service.url)
    sid = client.submit(SPEC, key="first-study")
    assert client.submit(SPEC, key="first-study") == sid  # idempotent
    final = client.wait(sid, timeout=240, progress=False)
    assert final["state"] == "done" and final["progress"]["cells_done"] == 72
    basin = client.basin(sid, 4.3)
    assert basin.dims == ("x_s1", "v_s1") and basin.shape == (6, 4) and basin.omega == 4.3
    bif = client.bifurcation(sid, x=0.6, y=1.0)
    assert bif.dims == ("omega", "record") and bif.shape == (3, 16)
    remote = client.open(sid)  # xarray over fsspec's HTTP filesystem
    assert remote.sizes["omega"] == 3
    r = direct(SPEC, 1)
    np.testing.assert_array_equal(remote.poincare.values[1].reshape(24, 16, 2), r.poincare[:, :, [0, 3]])
    np.testing.assert_array_equal(remote.label.values[1], basin.values)
    for path in ("dsr", "events", "attractors?value=4.4", "trajectory?value=4.4&x=0&y=0&periods=2",
                 "escape-rates", "lifetime?value=4.3", "trajectory?scan=4.3&x=0.6&y=1&periods=2&transient=true"):
        assert httpx.get(f"{service.url}/studies/{sid}/{path}", timeout=60).status_code == 200, path
    # the trajectory shows the stored cell: its class, its transient ending on its stored state
    stored = remote.isel(omega=1).sel(x_s1=0.6, v_s1=1.0, method="nearest")
    tr = client.trajectory(sid, 4.3, 0.6, 1.0, periods=2, transient=True)
    assert tr.attrs["transient_periods"] == int(stored.transient_periods)
    assert tr.sizes["period"] == int(stored.transient_periods)
    if int(stored.motion) == 1:
        assert tr.attrs["motion"] == attractor_name(1, int(stored.period)) and tr.attrs["replay_distance"] < 0.05
    else:
        assert tr.attrs["replay_distance"] == 0.0
    rates = client.escape_rates(sid)
    assert list(rates.omega) == [4.4, 4.3, 4.2] and (rates.escape_at_risk >= 0).all()
    assert client.survival(sid).dims == ("omega", "survival_time")
    csv = httpx.get(f"{service.url}/studies/{sid}/export", params={"table": "escapes"}, timeout=60)
    assert csv.status_code == 200 and csv.text.splitlines()[0].startswith("omega,escape_rate,")
    nc = httpx.get(f"{service.url}/studies/{sid}/export", params={"table": "escapes", "format": "netcdf"}, timeout=60)
    assert nc.status_code == 200
    (service.data / "escapes.nc").write_bytes(nc.content)
    with xr.open_dataset(service.data / "escapes.nc") as escapes:
        assert escapes.survival.dims == ("omega", "survival_time")
        np.testing.assert_allclose(escapes.escape_rate.values, rates.escape_rate.values)
    at = client.fractions_at(sid, 1000)  # the fractions a 1,000-period brute force would find, with errors
    assert list(at.columns) == ["scan_index", "omega", "label", "name", "fraction", "fraction_err"]
    np.testing.assert_allclose(at.groupby("scan_index").fraction.sum().values, 1.0)
    assert set(at.omega) == {4.4, 4.3, 4.2} and (at.fraction_err >= 0).all()
    r = httpx.get(f"{service.url}/studies/{sid}/fates", params={"at_periods": -1})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "at_periods"]
    life = client.lifetime(sid, 4.3)
    np.testing.assert_array_equal(life.values, remote.transient_periods.values[1])
    assert httpx.get(f"{service.url}/studies/{sid}/basin", params={"value": 9.0}).status_code == 422
    assert httpx.get(f"{service.url}/studies/{sid}/trajectory", params={"scan": 4.4, "x": 50, "y": 0}).json()[
        "detail"][0]["loc"] == ["query", "x"]
    for path in ("basin?value=4.3&format=png", "bifurcation?format=png", "dsr?format=png", "fractions?format=png",
                 "branches?format=png", "sections?format=png", "trajectory?value=4.4&x=0&y=0&periods=4&format=png",
                 "escape-rates?format=png", "lifetime?value=4.3&format=png",
                 "trajectory?scan=4.3&x=0.6&y=1&periods=4&transient=true&format=png"):
        r = httpx.get(f"{service.url}/studies/{sid}/{path}", timeout=60)
        assert r.status_code == 200, r.text
        assert r.headers["content-type"] == "image/png" and r.content[:4] == b"\x89PNG"
        (service.data / (path.split("?")[0] + ("-transient" if "transient" in path else ""))).with_suffix(
            ".png").write_bytes(r.content)
    # the store is served read-only and confined to the study's directory
    assert httpx.get(f"{service.url}/studies/{sid}/zarr/zarr.json").status_code == 200
    assert httpx.get(f"{service.url}/studies/{sid}/zarr/%2e%2e/%2e%2e/registry.db").status_code == 404
    assert httpx.put(f"{service.url}/studies/{sid}/zarr/zarr.json", content=b"x").status_code == 405
    listed = httpx.get(f"{service.url}/studies", params={"state": "done"}).json()
    assert sid in [s["id"] for s in listed["items"]]


def test_a_sampled_study_reports_fractions_with_errors_everywhere(service):
    """Basin stability through the service: fractions with standard errors and N in JSON,
    figures and the client; the sampled states of one attractor; a grid's fractions carry
    the (approximate) binomial error too."""
    client = Client(service.url)
    spec = {"params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1}, "scan": {"name": "omega", "values": [4.14]},
            "samples": {"coords": ["x_s", "v_s"], "bounds": {"x_s": [-3, 3], "v_s": [-3, 3]}, "n": 16, "seed": 1},
            "integration": {"n_record": 16, "steps_per_period": 128}, "store": {"chunk_x": 8, "chunk_y": 1}}
    bad = {**spec, "samples": {**spec["samples"], "bounds": {"x_s": [-3, 3]}}}
    r = httpx.post(f"{service.url}/studies", json={"spec": bad})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "spec", "samples", "bounds"]
    sid = client.submit(spec)
    final = client.wait(sid, timeout=240, progress=False)
    assert final["state"] == "done" and final["progress"]["cells_done"] == 16
    f = client.fractions(sid)
    assert f.fraction.dims == ("branch", "omega") and list(f.n.values) == [16]
    assert float(f.fraction.sum()) == pytest.approx(1.0)
    np.testing.assert_allclose(f.fraction_err.values, np.sqrt(f.fraction.values * (1 - f.fraction.values) / 16))
    rows = client.basin_stability(sid)
    assert set(rows.stop) == {"n"} and (rows.n == 16).all() and rows.fraction_err.notna().all()
    top = rows.loc[rows.fraction.idxmax()]
    mine = client.samples(sid, 4.14, ["x_s1", "v_s1"], label=int(top.label))
    assert len(mine) == round(top.fraction * 16) and (mine.label == top.label).all()
    assert list(mine.columns) == ["sample", "label", "branch", "x_s1", "v_s1"]
    assert len(client.plot(sid, "samples", value=4.14)) > 1000
    for path in ("samples?value=4.14&format=png", "samples?value=4.14&coords=x_s1,x_s2&format=png",
                 "fractions?format=png", "trajectory?value=4.14&x=3&y=0&periods=2&format=png"):
        r = httpx.get(f"{service.url}/studies/{sid}/{path}", timeout=60)
        assert r.status_code == 200 and r.content[:4] == b"\x89PNG", (path, r.text)
    assert httpx.get(f"{service.url}/studies/{sid}/basin", params={"value": 4.14}).status_code == 409
    r = httpx.get(f"{service.url}/studies/{sid}/samples", params={"value": 4.14, "coords": "x_s9"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "coords"]
    grid = client.submit(SPEC, key="first-study")  # the grid study of the first test (or a new one)
    client.wait(grid, timeout=240, progress=False)
    g = httpx.get(f"{service.url}/studies/{grid}/fractions").json()
    assert g["n"] == [24, 24, 24] and set(g["branches_err"]) == set(g["branches"])
    assert "fraction_err" in client.basin_stability(grid).columns


def test_bad_input_gets_422_with_the_field(service):
    r = httpx.post(f"{service.url}/studies", json={"spec": {**SPEC, "params": {"D1": -1.0}}})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"][-2:] == ["params", "D1"]
    r = httpx.post(f"{service.url}/studies", json={"spec": {**SPEC, "mode": "sideways"}})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"][:3] == ["body", "spec", "mode"]
    assert httpx.get(f"{service.url}/studies/nope").status_code == 404
    # an honest first run: no giant default job, every model error, a suggestion for a typo
    r = httpx.post(f"{service.url}/studies", json={"spec": {}})
    assert r.status_code == 422 and {tuple(e["loc"][-1:]) for e in r.json()["detail"]} == {("scan",), ("grid",)}
    r = httpx.post(f"{service.url}/studies", json={"spec": {**SPEC, "params": {"Omega": 2.0, "zeta": 0.1}}})
    msgs = {e["loc"][-1]: e["msg"] for e in r.json()["detail"]}
    assert r.status_code == 422 and "did you mean omega" in msgs["Omega"] and "zeta_s" in msgs["zeta"]
    r = httpx.post(f"{service.url}/studies", json={"spec": {**SPEC, "params": {"D1": -1.0, "mu_s": 3.0}}})
    assert r.status_code == 422 and {e["loc"][-1] for e in r.json()["detail"]} == {"D1", "mu_s"}
    big = {**SPEC, "scan": {"name": "omega", "start": 5.0, "stop": 0.01, "num": 500},
           "grid": {"x": {"coord": "x_s"}, "y": {"coord": "v_s"}}}
    r = httpx.post(f"{service.url}/studies", json={"spec": big})
    assert r.status_code == 422 and "max_cells" in r.json()["detail"][0]["msg"]
    assert httpx.get(f"{service.url}/studies", params={"state": "sleeping"}).status_code == 422


def test_cancel_and_delete(service):
    client = Client(service.url)
    big = {**SPEC, "scan": {"name": "omega", "values": list(np.linspace(4.4, 3.0, 60))},
           "integration": {"n_transient": 600, "n_record": 32, "steps_per_period": 256, "early_stop": False}}
    sid = client.submit(big)
    deadline = time.time() + 60
    while client.status(sid)["state"] != "running" and time.time() < deadline:
        time.sleep(0.1)
    assert httpx.delete(f"{service.url}/studies/{sid}").status_code == 409  # running: cancel first
    while client.status(sid)["progress"]["blocks_done"] < 1 and time.time() < deadline:
        time.sleep(0.1)
    partial = client.basin(sid, 4.4)  # queryable while running: labelled on the fly
    assert partial.shape == (6, 4) and (partial.values >= 0).any()
    client.cancel(sid)
    assert client.wait(sid, timeout=120, progress=False)["state"] == "cancelled"
    with pytest.raises(ServiceError) as err:
        client.cancel(sid)
    assert err.value.status == 409
    assert httpx.delete(f"{service.url}/studies/{sid}").status_code == 204
    assert httpx.get(f"{service.url}/studies/{sid}").status_code == 404


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_two_studies_run_at_once_and_both_complete(service):
    client = Client(service.url)
    specs = [{**SPEC, "scan": {"name": "omega", "values": list(np.linspace(4.4, 3.6, 6))},
              "integration": {"n_transient": 250, "n_record": 16, "steps_per_period": 128, "early_stop": False}},
             {**SPEC, "params": {"F1": 0.1, "F2": 0.1}, "scan": {"name": "eps", "values": [0.005, 0.01, 0.02, 0.03, 0.04, 0.05]},
              "integration": {"n_transient": 250, "n_record": 16, "steps_per_period": 128, "early_stop": False}}]
    ids = [client.submit(s) for s in specs]
    both_running = False
    deadline = time.time() + 300
    while time.time() < deadline:
        states = [client.status(i)["state"] for i in ids]
        both_running |= states == ["running", "running"]
        if all(s == "done" for s in states):
            break
        time.sleep(0.2)
    assert both_running and all(client.status(i)["state"] == "done" for i in ids)
    for spec, sid in zip(specs, ids):
        ds = client.open(sid)
        np.testing.assert_array_equal(ds.poincare.values[5].reshape(24, 16, 2), direct(spec, 5).poincare[:, :, [0, 3]])


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_restart_mid_study_resumes_with_identical_results(tmp_path):
    svc = Service(tmp_path).start()
    spec = {**SPEC, "scan": {"name": "omega", "values": list(np.linspace(4.4, 3.3, 12))},
            "integration": {"n_transient": 600, "n_record": 16, "steps_per_period": 256, "early_stop": False}}
    client = Client(svc.url)
    sid = client.submit(spec)
    deadline = time.time() + 120
    while time.time() < deadline and client.status(sid)["progress"]["blocks_done"] < 2:
        time.sleep(0.1)
    at_kill = client.status(sid)
    svc.kill()  # the service, its cluster and workers: gone mid-study
    assert at_kill["state"] == "running" and at_kill["progress"]["blocks_done"] < at_kill["progress"]["blocks_total"]
    svc2 = Service(tmp_path, port=svc.port).start()
    try:
        final = Client(svc2.url).wait(sid, timeout=300, progress=False)
        assert final["state"] == "done"
        ds = queries.open_study(str(tmp_path / "studies" / f"{sid}.zarr"))
        for k in (0, 11):
            np.testing.assert_array_equal(ds.poincare.values[k].reshape(24, 16, 2), direct(spec, k).poincare[:, :, [0, 3]])
    finally:
        svc2.stop()


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_the_processes_the_service_starts_end_with_it(tmp_path):
    """SIGTERM to the service process alone (as `docker stop` and systemd send it): its
    cluster, the render pool and multiprocessing's resource tracker end with it, checked
    by PID (the render child and the tracker used to outlive it)."""
    import os
    import signal

    import psutil

    svc = Service(tmp_path).start()
    try:
        main = psutil.Process(svc.proc.pid)
        # the cluster's nannies and workers, the render processes (started with the service),
        # the resource tracker
        started = wait_for(lambda: [p for p in main.children(recursive=True)]
                           if any("spawn_main" in " ".join(p.cmdline()) for p in main.children()) else None,
                           30, "the render processes")
        os.kill(svc.proc.pid, signal.SIGTERM)
        svc.proc.wait(timeout=60)
        gone, alive = psutil.wait_procs(started, timeout=30)
        assert not alive, [(p.pid, p.cmdline()[:4]) for p in alive]
    finally:
        svc.stop()


def test_figures_for_a_paper_units_and_a_cells_time_series(service, tmp_path):
    """The same study as the first test (same key): publication output, unknown parameters
    refused by name, every state coordinate and the spectrum of a cell, `pgt fetch --what
    trajectory`, units in /parameters, the store over HTTP in the study's names."""
    import re
    import subprocess
    import sys

    client = Client(service.url)
    sid = client.submit(SPEC, key="first-study")
    assert client.wait(sid, timeout=240, progress=False)["state"] == "done"
    base = f"{service.url}/studies/{sid}"
    r = httpx.get(f"{base}/bifurcation", params={"format": "png", "widht": "85mm"}, timeout=60)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "widht"]
    assert "width" in r.json()["detail"][0]["msg"]  # the message lists what the route takes
    svg = httpx.get(f"{base}/bifurcation", params={"format": "svg", "width": "85mm", "height": "60mm",
                                                   "font_size": 7, "title": "false"}, timeout=60)
    assert svg.status_code == 200, svg.text
    width = float(re.search(r'<svg[^>]*width="([0-9.]+)pt"', svg.text).group(1))
    assert abs(width - 85 / 25.4 * 72) < 0.5 and "<text" in svg.text
    (service.data / "bifurcation-85mm.svg").write_bytes(svg.content)
    assert httpx.get(f"{base}/dsr", params={"format": "png", "panel": "phase"}, timeout=60).json()["detail"][0][
        "loc"] == ["query", "panel"]
    assert httpx.get(f"{base}/basin", params={"value": 4.3, "format": "png", "width": "900mm"}).status_code == 422
    tr = client.trajectory(sid, 4.3, 0.6, 1.0, periods=64, coord="x_s1")
    assert {f"{c}{i}" for c in ("x_s", "v_s", "x_r", "v_r") for i in (1, 2, 3)} <= set(tr.data_vars)
    peak = float(tr.frequency[int(tr.spectrum.argmax())])
    assert abs(peak - round(peak)) < 1 / 64 + 1e-9  # a periodic response peaks at a harmonic of f_mesh (or n/p)
    out = tmp_path / "cell.nc"
    done = subprocess.run([sys.executable, "-m", "service.cli", "fetch", sid, "--what", "trajectory", "--value",
                           "4.3", "--x", "0.6", "--y", "1", "--periods", "16", "--out", str(out), "--url",
                           service.url], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    with xr.open_dataset(out) as cell:
        assert cell.sizes["point"] == 16 and "v_r3" in cell
    rows = {p["name"]: p for p in httpx.get(f"{service.url}/parameters").json()["parameters"]}
    assert rows["omega"]["unit"] == "w_n" and rows["eps1"]["description"]
    remote = xr.open_zarr(f"{base}/zarr")  # any zarr reader over HTTP: the study's names
    assert {"omega", "x_s1", "v_s1"} <= set(remote.dims)
