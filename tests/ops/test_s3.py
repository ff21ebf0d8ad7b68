"""Stores on an S3-compatible object store: moto's S3 server as a local
process on 127.0.0.1. A study runs there through `pgt run` and through the service, resumes
after a killed process or worker, and reads back bit for bit what the same spec gives on
local disk, through xarray, the queries and the /zarr route."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import httpx
import numpy as np
import pytest
import xarray as xr

pytest.importorskip("moto")
s3fs = pytest.importorskip("s3fs")

from api.client import Client  # noqa: E402
from worker.run.campaign import run_study  # noqa: E402

from procs import ROOT, Scheduler, Service, free_port, kill, spawn, wait_for  # noqa: E402

CREDS = {"AWS_ACCESS_KEY_ID": "testing", "AWS_SECRET_ACCESS_KEY": "testing", "AWS_DEFAULT_REGION": "us-east-1"}
SPEC = {
    "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
    "scan": {"name": "omega", "values": [4.4, 4.2, 4.0, 3.9]},
    "grid": {"x": {"coord": "x_s", "num": 6}, "y": {"coord": "v_s", "num": 4}},
    "integration": {"n_transient": 300, "n_record": 16, "steps_per_period": 256, "transient_budget": 1200},
    "store": {"chunk_scan": 1, "chunk_x": 3, "chunk_y": 4},
}


@pytest.fixture(scope="module")
def s3(tmp_path_factory, monkeypatch_module):
    port = free_port()
    log = tmp_path_factory.mktemp("moto") / "moto.log"
    proc = spawn([sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)], CREDS, log)
    endpoint = f"http://127.0.0.1:{port}"
    try:
        wait_for(lambda: httpx.get(endpoint, timeout=2).status_code < 500, 60, "moto server")
        for k, v in CREDS.items():
            monkeypatch_module.setenv(k, v)
        fs = s3fs.S3FileSystem(endpoint_url=endpoint, skip_instance_cache=True)
        fs.mkdir("pgt")
        yield {"endpoint": endpoint, "options": {"endpoint_url": endpoint}, "fs": fs}
    finally:
        kill(proc)


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The same spec on local disk: what every object-store result must equal bit for bit."""
    url = str(tmp_path_factory.mktemp("local") / "s.zarr")
    run_study(url, SPEC, n_workers=1)
    return xr.open_zarr(url)


def assert_same(ds: xr.Dataset, local: xr.Dataset) -> None:
    assert set(ds.data_vars) == set(local.data_vars)
    for name in local.data_vars:
        np.testing.assert_array_equal(ds[name].values, local[name].values, err_msg=name)


@pytest.mark.slow
def test_pgt_run_on_s3_resumes_after_a_kill_and_equals_local_disk(tmp_path, s3, local):
    url = "s3://pgt/cli/s.zarr"
    env = {**CREDS, "FSSPEC_S3": json.dumps(s3["options"])}  # fsspec's own configuration variable
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(SPEC))
    run = spawn([sys.executable, "-m", "service.cli", "run", str(spec), "--store", url, "--workers", "1"], env,
                tmp_path / "run.log")
    t0 = time.monotonic()
    fs = s3["fs"]
    wait_for(lambda: fs.invalidate_cache() or len([p for p in fs.ls("pgt/cli/s.zarr/progress") if ".partial-" not in p])
             >= 3 if fs.exists("pgt/cli/s.zarr/progress") else None, 240, "three blocks on S3")
    kill(run)  # SIGKILL: the CLI and its workers, mid-study
    killed_after = time.monotonic() - t0
    fs.invalidate_cache()
    done_before = len([p for p in fs.ls("pgt/cli/s.zarr/progress") if ".partial-" not in p])
    assert 3 <= done_before < 8, done_before
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-m", "service.cli", "run", "--resume", "--store", url, "--workers", "1"],
                         cwd=ROOT, env={**__import__("os").environ, **env}, capture_output=True, text=True, timeout=400)
    resumed = time.monotonic() - t0
    assert out.returncode == 0, out.stderr
    out = subprocess.run([sys.executable, "-m", "service.cli", "verify", url], cwd=ROOT,
                         env={**__import__("os").environ, **env}, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "8 blocks verified" in out.stdout, out.stdout + out.stderr
    assert_same(xr.open_zarr(url, storage_options=s3["options"]), local)
    print(f"pgt on S3: killed after {killed_after:.1f} s with {done_before}/8 blocks, resume took {resumed:.1f} s")


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_service_on_s3_survives_a_killed_worker_and_serves_the_local_results(tmp_path, s3, local):
    sched = Scheduler().start()
    workers = [sched.worker(), sched.worker()]
    env = {**CREDS, "PGT_SCHEDULER": sched.address, "PGT_STORE_URL": "s3://pgt/service/",
           "PGT_STORE_OPTIONS": json.dumps(s3["options"])}
    svc = Service(tmp_path, env)
    try:
        svc.start()
        client = Client(svc.url)
        t0 = time.monotonic()
        sid = client.submit(SPEC)
        wait_for(lambda: client.status(sid)["progress"]["blocks_done"] >= 2, 240, "two blocks")
        kill(workers[0])  # SIGKILL mid-study: its block is rescheduled (idempotent)
        workers.append(sched.worker())
        final = client.wait(sid, timeout=400, progress=False)
        took = time.monotonic() - t0
        assert final["state"] == "done" and final["runs"] == 1, final
        assert not (tmp_path / "studies").exists()  # nothing went to local disk
        url = f"s3://pgt/service/{sid}.zarr"
        assert_same(xr.open_zarr(url, storage_options=s3["options"]), local)
        # the queries and the store route answer what local disk gives
        from service.deps import clean as _clean
        from worker import queries

        r = httpx.get(f"{svc.url}/studies/{sid}/bifurcation", timeout=60)
        assert r.status_code == 200
        want = queries.bifurcation(local, "x_s1").load()
        assert r.json()["points"] == json.loads(json.dumps(_clean(want.values)))
        r = httpx.get(f"{svc.url}/studies/{sid}/basin", params={"value": 4.2}, timeout=60)
        assert r.status_code == 200
        assert r.json()["labels"] == _clean(queries.basin(local, 4.2).values)
        assert httpx.get(f"{svc.url}/studies/{sid}/basin", params={"value": 4.2, "format": "png"},
                         timeout=120).status_code == 200
        meta = httpx.get(f"{svc.url}/studies/{sid}/zarr/zarr.json", timeout=30)
        assert meta.status_code == 200 and json.loads(meta.content)["zarr_format"] == 3
        chunk = httpx.get(f"{svc.url}/studies/{sid}/zarr/poincare/c/1/0/0/0/0", timeout=30)
        assert chunk.status_code == 200 and chunk.content == s3["fs"].cat_file(
            f"pgt/service/{sid}.zarr/poincare/c/1/0/0/0/0")
        for bad in ("../x", "poincare/../../x", "poincare", "nope"):
            assert httpx.get(f"{svc.url}/studies/{sid}/zarr/{bad}", timeout=30).status_code == 404, bad
        # a resume of a clean done store is refused after a deep verify over S3; delete removes it
        assert httpx.post(f"{svc.url}/studies/{sid}/resume", timeout=60).status_code == 409
        assert httpx.delete(f"{svc.url}/studies/{sid}", timeout=60).status_code == 204
        s3["fs"].invalidate_cache()
        assert not s3["fs"].exists(f"pgt/service/{sid}.zarr/zarr.json")
        print(f"service on S3 with a killed worker: {took:.1f} s")
    finally:
        svc.stop()
        for w in workers:
            kill(w)
        kill(sched.proc)
