"""Operational drills with real processes: SIGTERM drain and resume, a lost
scheduler (short and > 30 s), a database outage, two service processes on one registry,
a cancel that must stop a long block, failed and damaged studies resumed, hostile input
over HTTP and the CLI, authentication. Traffic goes to 127.0.0.1 only; every wait is
bounded in time."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import numpy as np
import pytest

import pgtcore
from worker import queries
from api.client import Client
from service.registry import Registry

from helpers import SMALL_SPEC, direct
from procs import ROOT, Postgres, Scheduler, Service, kill, wait_for

DATA = Path(__file__).resolve().parents[1] / "data" / "hostile"
TOKEN = "drill-token"

SMALL = SMALL_SPEC
# ~1 s a block on one core, 12 blocks: long enough to interrupt in the middle
MEDIUM = {**SMALL, "scan": {"name": "omega", "values": [float(v) for v in np.linspace(4.4, 3.3, 6)]},
          "integration": {"n_transient": 600, "n_record": 16, "steps_per_period": 256, "early_stop": False}}


def same_as_direct(store: Path, spec: dict, ks=(0, -1)) -> None:
    ds = queries.open_study(str(store))
    n = len(spec["scan"]["values"])
    for k in ks:
        k = k % n
        np.testing.assert_array_equal(ds.poincare.values[k].reshape(24, 16, 2), direct(spec, k).poincare[:, :, [0, 3]])


def blocks_done(client: Client, sid: str, n: int = 1) -> dict:
    st = client.status(sid)
    return st if st["progress"]["blocks_done"] >= n and st["state"] == "running" else None


@pytest.fixture(scope="module")
def svc(tmp_path_factory):
    """One service with a token, short leases and a generous per-cell limit (the cancel drill
    needs one long block), shared by the drills that do not restart it."""
    s = Service(tmp_path_factory.mktemp("drill"), {"PGT_API_TOKEN": TOKEN, "PGT_LEASE_SECONDS": "5",
                                                   "PGT_MAX_STEPS_PER_CELL": "4e8", "PGT_MAX_BLOCK_STEPS": "4e8"})
    s.start()
    yield s
    s.stop()


# -- 1. stops and restarts --------------------------------------------------------------------
@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_sigterm_drains_requeues_and_the_next_start_resumes(tmp_path):
    svc = Service(tmp_path).start()
    client = Client(svc.url)
    sid = client.submit(MEDIUM)
    wait_for(lambda: blocks_done(client, sid, 2), 120, "two blocks")
    t0 = time.monotonic()
    svc.signal(signal.SIGTERM)  # what docker stop and systemd send
    svc.proc.wait(timeout=40)
    drained = time.monotonic() - t0
    rec = Registry(f"sqlite:///{tmp_path / 'registry.db'}").get(sid)
    assert rec.state == "queued" and "service stopping" in (rec.error or ""), (rec.state, rec.error)
    assert drained < 30, drained
    svc2 = Service(tmp_path, port=svc.port).start()
    try:
        final = Client(svc2.url).wait(sid, timeout=240, progress=False)
        assert final["state"] == "done" and final["runs"] == 2
        same_as_direct(tmp_path / "studies" / f"{sid}.zarr", MEDIUM)
    finally:
        svc2.stop()
    print(f"SIGTERM drain took {drained:.1f} s")


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
@pytest.mark.parametrize("outage", [3, 35])
def test_scheduler_outage_interrupts_reconnects_and_resumes(tmp_path, outage):
    sched = Scheduler().start()
    workers = [sched.worker()]
    svc = Service(tmp_path, {"PGT_SCHEDULER": sched.address})
    try:
        svc.start()
        client = Client(svc.url)
        sid = client.submit(MEDIUM)
        wait_for(lambda: blocks_done(client, sid, 1), 120, "a block")
        kill(sched.proc)
        for w in workers:
            kill(w)
        t0 = time.monotonic()
        wait_for(lambda: httpx.get(f"{svc.url}/ready", timeout=5).status_code == 503, 15, "/ready 503")
        took = time.monotonic() - t0
        r = httpx.get(f"{svc.url}/ready", timeout=5)
        assert r.status_code == 503 and r.json()["scheduler"] is False
        assert r.elapsed.total_seconds() < 4  # the truth, and quickly
        assert client.status(sid)["state"] in ("queued", "running")  # never failed
        time.sleep(outage)
        sched = Scheduler(sched.port).start()
        workers = [sched.worker()]
        wait_for(lambda: httpx.get(f"{svc.url}/ready", timeout=5).status_code == 200, 90, "/ready again")
        final = client.wait(sid, timeout=300, progress=False)
        assert final["state"] == "done", final
        same_as_direct(tmp_path / "studies" / f"{sid}.zarr", MEDIUM)
        sid2 = client.submit(SMALL)  # and it keeps running new studies
        assert client.wait(sid2, timeout=120, progress=False)["state"] == "done"
        print(f"outage {outage} s: /ready said 503 after {took:.1f} s")
    finally:
        svc.stop()
        for w in workers:
            kill(w)
        kill(sched.proc)


@pytest.fixture
def postgres():
    pg = Postgres()
    if not pg.available:
        pytest.skip("PostgreSQL server binaries are not installed")
    pg.init()
    yield pg
    pg.destroy()


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_database_outage_gives_503_and_the_study_continues(tmp_path, postgres):
    svc = Service(tmp_path, {"PGT_DATABASE_URL": postgres.url}).start()
    try:
        client = Client(svc.url)
        sid = client.submit(MEDIUM)
        wait_for(lambda: blocks_done(client, sid, 1), 120, "a block")
        postgres.stop()
        r = httpx.get(f"{svc.url}/studies/{sid}", timeout=10)
        assert r.status_code == 503 and r.headers["retry-after"]
        assert httpx.post(f"{svc.url}/studies", json={"spec": SMALL}, timeout=10).status_code == 503
        assert httpx.get(f"{svc.url}/studies", timeout=10).status_code == 503
        assert httpx.get(f"{svc.url}/health", timeout=10).status_code == 200
        ready = httpx.get(f"{svc.url}/ready", timeout=10)
        assert ready.status_code == 503 and ready.json()["database"] is False
        time.sleep(8)
        postgres.start()
        final = client.wait(sid, timeout=300, progress=False)
        assert final["state"] == "done" and final["progress"]["cells_done"] == 144
        same_as_direct(tmp_path / "studies" / f"{sid}.zarr", MEDIUM)
        assert httpx.delete(f"{svc.url}/studies/{sid}").status_code == 204
    finally:
        svc.stop()


# -- 2. one owner per study -------------------------------------------------------------------
@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_two_services_share_one_registry_and_take_over_only_expired_leases(tmp_path, postgres):
    env = {"PGT_DATABASE_URL": postgres.url, "PGT_WORKERS": "1", "PGT_LEASE_SECONDS": "4"}
    a = Service(tmp_path, env).start()
    b = Service(tmp_path, env).start()
    try:
        ca, cb = Client(a.url), Client(b.url)
        specs = [{**SMALL, "scan": {"name": "omega", "values": [4.4 - 0.1 * i, 4.3 - 0.1 * i]}} for i in range(4)]
        ids = [(ca if i % 2 else cb).submit(s) for i, s in enumerate(specs)]
        finals = [ca.wait(i, timeout=240, progress=False) for i in ids]
        assert all(f["state"] == "done" and f["runs"] == 1 for f in finals), finals  # nothing ran twice
        assert len({f["owner"] for f in finals}) == 2  # both processes took work
        # the owner dies: the other one takes over, but only after the lease expired
        sid = ca.submit(MEDIUM)
        st = wait_for(lambda: blocks_done(ca, sid, 1), 120, "a block")
        victim = a if st["owner"] and str(a.proc.pid) in st["owner"].split(":")[1] else b
        survivor = b if victim is a else a
        victim.kill()
        final = Client(survivor.url).wait(sid, timeout=300, progress=False)
        assert final["state"] == "done" and final["runs"] == 2 and final["owner"] != st["owner"]
        same_as_direct(tmp_path / "studies" / f"{sid}.zarr", MEDIUM)
    finally:
        a.stop()
        b.stop()


# -- 4. cancel stops a running block ---------------------------------------------------------------
# one block of 256 cells, long by spec (~20 s on a free core): 16 slices of 16 cells, ~1 s each
@contextmanager
def service_on_external_cluster(tmp_path: Path, workers: int) -> Iterator[tuple]:
    """(dask client, service): a service whose study cluster is an external scheduler with
    `workers` worker processes, which the test can watch (what runs where, restarts)."""
    from distributed import Client as DaskClient

    sched = Scheduler().start()
    procs = [sched.worker() for _ in range(workers)]
    svc = Service(tmp_path, {"PGT_SCHEDULER": sched.address})
    try:
        with DaskClient(sched.address, timeout=30) as dask:
            dask.wait_for_workers(workers, timeout=120)
            svc.start()
            yield dask, svc
    finally:
        svc.stop()
        for w in procs:
            kill(w)
        kill(sched.proc)


def running_keys(dask) -> set:
    """The task keys processing on any worker now."""
    return {k for ks in dask.processing().values() for k in ks}


def submit_and_wait_for_its_block(client: Client, dask, spec: dict, timeout: float) -> tuple[str, set]:
    """Submit `spec`; once a block of it runs on a worker, (study id, the running task keys)."""
    sid = client.submit(spec)
    wait_for(lambda: any(ks for ks in dask.processing().values()), timeout, "the block on a worker")
    return sid, running_keys(dask)


LONG = {**SMALL, "scan": {"name": "omega", "values": [4.4]}, "grid": {"x": {"coord": "x_s", "num": 16},
        "y": {"coord": "v_s", "num": 16}}, "integration": {"method": "fixed", "n_transient": 2000, "n_record": 16,
        "steps_per_period": 256}, "store": {"chunk_scan": 1, "chunk_x": 16, "chunk_y": 16}}


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_cancel_stops_a_long_running_block_within_seconds_and_disturbs_nobody(tmp_path):
    """Cooperative: the block sees the store's cancel flag between slices and returns; the
    workers are not restarted and the other study's blocks run on undisturbed."""
    with service_on_external_cluster(tmp_path, 2) as (dask, svc):
        before = set(dask.scheduler_info()["workers"])
        client = Client(svc.url)
        sid, long_block = submit_and_wait_for_its_block(client, dask, LONG, 60)
        other = client.submit(MEDIUM)
        wait_for(lambda: blocks_done(client, other, 1), 120, "the other study's first block")
        t0 = time.monotonic()
        client.cancel(sid)
        final = client.wait(sid, timeout=60, poll=0.1, progress=False)
        took = time.monotonic() - t0  # cancelled is booked once the block has returned
        assert final["state"] == "cancelled" and took < 8, (final["state"], took)
        assert final["progress"]["blocks_done"] == 0
        assert not (tmp_path / "studies" / f"{sid}.zarr" / "progress" / "0.0.0").exists()  # not done
        # the cancelled block has left its worker (the other study's blocks may now use both)
        idle = wait_for(lambda: not (long_block & running_keys(dask)) or None,
                        10, "only the other study's blocks running")
        assert idle and set(dask.scheduler_info()["workers"]) == before  # no worker was restarted
        done = client.wait(other, timeout=300, progress=False)
        assert done["state"] == "done" and done["runs"] == 1, done
        same_as_direct(tmp_path / "studies" / f"{other}.zarr", MEDIUM)
        assert set(dask.scheduler_info()["workers"]) == before
        r = httpx.post(f"{svc.url}/studies/{sid}/resume")  # the cancelled study resumes from scratch
        assert r.status_code == 202
        assert client.wait(sid, timeout=300, progress=False)["state"] == "done"
        print(f"cancel of a running ~20 s block: cancelled after {took:.2f} s, workers kept")


# Table 1 at omega 2.7, eps 0.06: the paper's chaotic window (Fig. 11d), where cells wander to
# the transient budget; one 32 x 32 block of them, with shooting (n_transient 32, the default
# budget 5000). A 16 x 16 block at budget 3000 ended within the test's 20 s once the lockstep
# kernel became the default (~2x the scalar kernel's steps/s).
# one block of 48 x 48 cells: 32 x 32 ended within the 20 s before the cancel on an AVX-512 (Zen 5)
# host; a cancel's latency is one slice's whatever the block's size
CHAOTIC = {"params": {"eps1": 0.06, "eps2": 0.06}, "scan": {"name": "omega", "values": [2.7]},
           "grid": {"x": {"coord": "x_s", "num": 48}, "y": {"coord": "v_s", "num": 48}},
           "integration": {"transient_budget": 5000}, "store": {"chunk_scan": 1, "chunk_x": 48, "chunk_y": 48}}


@pytest.mark.slow
def test_cancel_of_a_block_of_expensive_cells_takes_effect_within_one_slice(tmp_path):
    """A cancel took 35 s when one legal 16-cell slice of chaotic cells was
    expensive (slices sized from n_transient), and the staged chaos verdict (settle_batch)
    advanced the whole block to the budget without looking at the flag. Slices are sized
    from the worst case per cell (worker.run.blocks.slice_cells: at most SLICE_STEPS = 5e6 RK4
    steps, tangents counted; on the lockstep kernel one group of 32 lanes), in the first records
    and in every settle stage. One slice of 32 cells at the worst case (5768 periods x 256
    steps) is 4.7e7 steps, ~2 s at the lockstep kernel's ~2.4e7 steps/s on one core; the
    orchestrator books the returned block within a few seconds more: 15 s. With settle_batch's stages unsliced (measured once
    by reverting worker/run/blocks.py) the cancel took 35.7 s; sliced, 0.3 s."""
    from worker.run.blocks import SLICE_STEPS, slice_cells
    from worker.study import Study

    study = Study.from_spec(CHAOTIC)
    cells = slice_cells(study)
    worst = study.worst_case_periods() * int(study.steps_per_period().max())
    # one group of lanes on the default lockstep kernel, else what fits SLICE_STEPS; far less than the block
    assert cells == max(SLICE_STEPS // worst, pgtcore.Integration().lanes) and cells * worst < 2304 * 5000 * 256 / 16
    with service_on_external_cluster(tmp_path, 1) as (dask, svc):
        before = set(dask.scheduler_info()["workers"])
        client = Client(svc.url)
        sid, block = submit_and_wait_for_its_block(client, dask, CHAOTIC, 120)
        time.sleep(20)  # past the first records (2304 cells x ~320 periods, ~9 s): into the settle stages
        assert block & running_keys(dask), "the block ended before the cancel"
        assert client.status(sid)["state"] == "running"
        t0 = time.monotonic()
        client.cancel(sid)
        final = client.wait(sid, timeout=120, poll=0.1, progress=False)
        took = time.monotonic() - t0
        free = wait_for(lambda: not (block & running_keys(dask)) or None,
                        30, "the worker free")
        freed = time.monotonic() - t0
        print(f"cancel of a chaotic block ({cells}-cell slices): cancelled after {took:.1f} s, worker free "
              f"after {freed:.1f} s")
        assert final["state"] == "cancelled" and took < 15, (final["state"], took)
        assert free and freed < 15, freed
        assert set(dask.scheduler_info()["workers"]) == before  # cooperative: no worker restarted


# -- 1 and 3: failed and damaged studies are resumed ------------------------------------------------
@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_failed_study_resumes_through_the_api_and_a_damaged_store_is_409_then_repaired(svc):
    client = Client(svc.url, token=TOKEN)
    auth = {"Authorization": f"Bearer {TOKEN}"}
    sid = client.submit(MEDIUM)
    wait_for(lambda: blocks_done(client, sid, 1), 120, "a block")
    vanished = svc.data / "studies" / f"{sid}.zarr"
    (vanished / "zarr.json").unlink()  # the data vanishes under the running study ...
    deadline = time.monotonic() + 10
    while vanished.exists() and time.monotonic() < deadline:  # ... while its workers still write chunks
        shutil.rmtree(vanished, ignore_errors=True)
        time.sleep(0.05)
    failed = client.wait(sid, timeout=120, progress=False)
    assert failed["state"] == "failed" and failed["error"]
    r = httpx.post(f"{svc.url}/studies/{sid}/resume", headers=auth)
    assert r.status_code == 202 and r.json()["state"] == "queued"
    assert client.wait(sid, timeout=240, progress=False)["state"] == "done"
    store = svc.data / "studies" / f"{sid}.zarr"
    same_as_direct(store, MEDIUM)
    assert httpx.post(f"{svc.url}/studies/{sid}/resume", headers=auth).status_code == 409  # clean: nothing to do
    grid = queries.open_study(str(store))
    x0, y0 = float(grid.x[0]), float(grid.y[0])  # a cell in the chunk damaged below
    chunk = store / "poincare" / "c" / "0" / "0" / "0" / "0" / "0"
    chunk.write_bytes(chunk.read_bytes()[:20])  # truncated
    # the points of a cell read the damaged chunk (the every-attractor figure is drawn from
    # the catalogue tables, which this damage does not touch)
    for path in ("bifurcation", f"bifurcation?format=png&x={x0}&y={y0}"):
        r = httpx.get(f"{svc.url}/studies/{sid}/{path}", headers=auth, timeout=60)
        assert r.status_code == 409 and "pgt verify" in r.json()["detail"], (r.status_code, r.text)
    assert httpx.post(f"{svc.url}/studies/{sid}/resume", headers=auth).status_code == 202
    assert client.wait(sid, timeout=240, progress=False)["state"] == "done"
    assert httpx.get(f"{svc.url}/studies/{sid}/bifurcation", headers=auth, timeout=60).status_code == 200
    same_as_direct(store, MEDIUM)


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_cancelled_study_resumes_through_the_cli(svc):
    client = Client(svc.url, token=TOKEN)
    sid = client.submit({**SMALL, "scan": {"name": "omega", "values": [4.0]}}, priority=-1000)
    client.cancel(sid)  # cancelled while queued (or just started)
    assert client.wait(sid, timeout=60, progress=False)["state"] == "cancelled"
    out = subprocess.run([sys.executable, "-m", "service.cli", "resume", sid, "--url", svc.url, "--token", TOKEN],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "queued" in out.stdout, out.stderr
    assert client.wait(sid, timeout=120, progress=False)["state"] == "done"
    bad = subprocess.run([sys.executable, "-m", "service.cli", "resume", sid, "--url", svc.url, "--token", TOKEN],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "409" in bad.stderr


# -- 6 and 7: hostile input and auth over HTTP -----------------------------------------------------
def test_hostile_corpus_gets_4xx_naming_the_field_and_the_connection_survives(svc):
    corpus = json.loads((DATA / "corpus.json").read_text())
    with httpx.Client(base_url=svc.url, headers={"Authorization": f"Bearer {TOKEN}",
                                                 "Content-Type": "application/json"}, timeout=30) as http:
        for case in corpus:
            r = http.post("/studies", content=case["body"])
            assert 400 <= r.status_code < 500, (case["name"], r.status_code, r.text)
            locs = [d["loc"] for d in r.json()["detail"]]
            want = ["body", *case["loc"]]
            assert any(loc[:len(want)] == want for loc in locs), (case["name"], locs)
            assert http.get("/health").status_code == 200  # same keep-alive connection
        big = b'{"spec": {}, "pad": "' + b"x" * 2_000_000 + b'"}'
        assert http.post("/studies", content=big).status_code == 413
        for q in ("basin?value=nan", "trajectory?scan=inf&x=0&y=0", "trajectory?scan=4.4&x=1e300&y=0"):
            assert http.get(f"/studies/none/{q}").status_code == 422, q


def test_idempotency_is_atomic_and_a_different_spec_is_409(svc):
    spec = {**SMALL, "scan": {"name": "omega", "values": [3.9]}}
    key = f"burst-{time.time_ns()}"
    results = []

    def post():
        r = httpx.post(f"{svc.url}/studies", json={"spec": spec}, timeout=60,
                       headers={"Authorization": f"Bearer {TOKEN}", "Idempotency-Key": key})
        results.append((r.status_code, r.json().get("id")))

    threads = [threading.Thread(target=post) for _ in range(30)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=90)
    codes = sorted(c for c, _ in results)
    assert len(results) == 30 and codes.count(202) == 1 and codes.count(200) == 29, codes
    assert len({i for _, i in results}) == 1
    other = {**spec, "scan": {"name": "omega", "values": [3.8]}}
    r = httpx.post(f"{svc.url}/studies", json={"spec": other}, timeout=30,
                   headers={"Authorization": f"Bearer {TOKEN}", "Idempotency-Key": key})
    assert r.status_code == 409 and r.json()["study"] == results[0][1]


def test_auth_401_with_challenge_and_the_dashboard_only_for_token_holders(svc):
    r = httpx.get(f"{svc.url}/studies")
    assert r.status_code == 401 and r.headers["www-authenticate"].startswith("Bearer")
    assert httpx.get(f"{svc.url}/studies", headers={"Authorization": f"Bearer {TOKEN}x"}).status_code == 401
    anonymous = httpx.get(f"{svc.url}/ready").json()
    assert anonymous["ready"] and "dashboard" not in anonymous
    link = httpx.get(f"{svc.url}/ready", headers={"Authorization": f"Bearer {TOKEN}"}).json()["dashboard"]
    assert link.startswith("http://127.0.0.1:")  # loopback only: the dashboard has no auth


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_pgt_prints_one_line_and_exits_nonzero_on_every_bad_input(tmp_path):
    store = str(tmp_path / "s.zarr")
    cases = [["run", str(f), "--store", store] for f in sorted(DATA.glob("*.yaml")) + sorted(DATA.glob("*.json"))
             if f.name != "corpus.json"]
    cases += [["run", str(tmp_path / "missing.yaml"), "--store", store], ["run", str(tmp_path), "--store", store],
              ["run", "--resume", "--store", str(tmp_path / "none.zarr")], ["info", str(tmp_path / "none.zarr")],
              ["verify", str(tmp_path / "none.zarr")], ["run", str(ROOT / "tests/data/paper_fig14.yaml"), "--store",
              store, "--workers", "-1"], ["run", str(ROOT / "tests/data/paper_fig14.yaml"), "--store", store,
              "--scheduler", "tcp://127.0.0.1:9"], ["bogus"], ["run"]]
    for args in cases:
        t0 = time.monotonic()
        out = subprocess.run([sys.executable, "-m", "service.cli", *args], cwd=ROOT, capture_output=True, text=True,
                             timeout=60)
        lines = out.stderr.strip().splitlines()
        assert out.returncode not in (0, 1) and len(lines) == 1 and lines[0].startswith("pgt"), (args, out.stderr)
        assert "Traceback" not in out.stderr and time.monotonic() - t0 < 30, args
    assert not (tmp_path / "s.zarr").exists()  # nothing half-created by a rejected run
