"""Operable overnight, second round, with real processes on 127.0.0.1: bounded
outputs (trajectories decimated, JSON and NetCDF limited by the operator), figures from the
cache before any store read, a resume that repairs every damage verify sees, no 5xx for
nested text, odd store keys, a tiny omega or a scheduler dying under /ready, the stale sign
of a registry that cannot be written, Idempotency-Key with another priority. Every loop is
bounded in count and time."""

from __future__ import annotations

import shutil
import sqlite3
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from api.client import Client
from worker.store import StudyStore

from helpers import SMALL_SPEC
from procs import Scheduler, Service, free_port, kill, wait_for

LIMITS = {"PGT_MAX_RESPONSE_VALUES": "1000", "PGT_MAX_EXPORT_BYTES": "1024", "PGT_MAX_TRAJECTORY_POINTS": "2000",
          "PGT_LEASE_SECONDS": "4"}
# one cell, 100000 RK4 steps a period: 64 periods are 6.4e6 steps, 367 MB of JSON before the series went in pieces
DENSE = {**SMALL_SPEC, "scan": {"name": "omega", "values": [4.4]},
         "grid": {"x": {"coord": "x_s", "start": 0.5, "num": 1}, "y": {"coord": "v_s", "start": 0.0, "num": 1}},
         "integration": {"method": "fixed", "n_transient": 2, "n_record": 2, "steps_per_period": 100000},
         "store": {"chunk_scan": 1, "chunk_x": 1, "chunk_y": 1}}


@pytest.fixture(scope="module")
def svc(tmp_path_factory):
    s = Service(tmp_path_factory.mktemp("overnight"), {**LIMITS, "PGT_STATUS_PORT": str(free_port())}).start()
    yield s
    s.stop()


def done(client: Client, spec: dict) -> str:
    sid = client.submit(spec)
    assert client.wait(sid, timeout=240, progress=False)["state"] == "done"
    return sid


def variant(k: int) -> dict:
    """SMALL at scan values of its own (a study per drill)."""
    return {**SMALL_SPEC, "scan": {"name": "omega", "values": [4.4 - 0.05 * k, 4.3 - 0.05 * k, 4.2 - 0.05 * k]}}


# -- 1. bounded outputs ----------------------------------------------------------------------------
@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_a_long_trajectory_is_decimated_and_status_keeps_answering(svc):
    client = Client(svc.url)
    sid = done(client, DENSE)
    latencies: list[float] = []
    stop = threading.Event()

    def poll() -> None:
        with httpx.Client(base_url=svc.url, timeout=30) as http:
            for _ in range(2000):  # bounded; ends with the trajectory request
                if stop.is_set():
                    return
                t = time.perf_counter()
                assert http.get(f"/studies/{sid}").status_code == 200
                latencies.append(time.perf_counter() - t)
                time.sleep(0.02)

    poller = threading.Thread(target=poll)
    poller.start()
    try:
        t0 = time.perf_counter()
        r = httpx.get(f"{svc.url}/studies/{sid}/trajectory", params={"scan": 4.4, "x": 0.5, "y": 0, "periods": 64},
                      timeout=120)
        took = time.perf_counter() - t0
    finally:
        stop.set()
        poller.join(timeout=60)
    assert r.status_code == 200, r.text
    tr = r.json()
    assert len(tr["t"]) <= 2000 and len(tr["x_s1"]) == len(tr["t"])
    assert tr["stride"] >= 64 * 100000 // 2000 and tr["points_integrated"] >= 64 * 100000
    assert len(tr["poincare"]["x_s1"]) == 64  # the Poincare points whole
    assert len(r.content) < 400_000, len(r.content)
    assert latencies and max(latencies) < 2.0, max(latencies)
    over = httpx.get(f"{svc.url}/studies/{sid}/trajectory", params={"scan": 4.4, "x": 0.5, "y": 0, "max_points": 5000})
    assert over.status_code == 422 and over.json()["detail"][0]["loc"] == ["query", "max_points"]
    assert "PGT_MAX_TRAJECTORY_POINTS" in over.json()["detail"][0]["msg"]
    print(f"trajectory of 6.4e6 steps: {len(r.content)} bytes in {took:.1f} s; status max "
          f"{1e3 * max(latencies):.0f} ms over {len(latencies)} requests meanwhile")


def test_json_results_and_exports_are_limited_by_the_operator(svc):
    client = Client(svc.url)
    sid = done(client, variant(1))
    r = httpx.get(f"{svc.url}/studies/{sid}/bifurcation", timeout=60)  # 3 x 24 cells x 16 points > 1000
    assert r.status_code == 422 and "PGT_MAX_RESPONSE_VALUES" in r.json()["detail"][0]["msg"], r.text
    one = httpx.get(f"{svc.url}/studies/{sid}/bifurcation", params={"x": 0.0, "y": 0.0}, timeout=60)
    assert one.status_code == 200 and np.asarray(one.json()["points"]).size == 3 * 16
    r = httpx.get(f"{svc.url}/studies/{sid}/export", params={"format": "netcdf"}, timeout=60)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "variables"], r.text
    assert "PGT_MAX_EXPORT_BYTES" in r.json()["detail"][0]["msg"]
    small = httpx.get(f"{svc.url}/studies/{sid}/export", params={"format": "netcdf", "variables": "period"},
                      timeout=60)
    assert small.status_code == 200 and small.content[:4] == b"\x89HDF"
    # the sent file is removed once sent (a background task after the last byte: bounded wait)
    wait_for(lambda: not list((svc.data / "exports").glob("*.nc")), 10, "the export file removed")


# -- 2. cheap reads first ----------------------------------------------------------------------------
def test_a_cached_figure_is_served_without_reading_the_store(svc):
    client = Client(svc.url)
    sid = done(client, variant(2))
    url = f"{svc.url}/studies/{sid}/basin"
    first = httpx.get(url, params={"value": 4.3, "format": "png"}, timeout=60)
    assert first.status_code == 200 and first.content[:4] == b"\x89PNG"
    store = svc.data / "studies" / f"{sid}.zarr"
    away = store.with_name(store.name + ".away")
    store.rename(away)  # any store read now fails
    try:
        again = httpx.get(url, params={"value": 4.3, "format": "png"}, timeout=60)
        assert again.status_code == 200 and again.content == first.content
        assert httpx.get(url, params={"value": 4.3}, timeout=60).status_code == 409  # JSON reads the store
    finally:
        away.rename(store)


def test_a_figure_carries_an_etag_and_a_repeat_with_it_is_304(svc):
    """HTTP caching: an ETag (the bytes' digest) and Cache-Control no-cache (revalidate on
    every use: a running study's figure changes); If-None-Match with it gives 304 and no body,
    also once the study's record has to be read again (RECENT_SECONDS, 1 s, later)."""
    client = Client(svc.url)
    sid = done(client, variant(5))
    url = f"{svc.url}/studies/{sid}/basin"
    params = {"value": 4.05, "format": "png", "dpi": 60}
    with httpx.Client(timeout=60) as http:
        first = http.get(url, params=params)
        assert first.status_code == 200 and first.content[:4] == b"\x89PNG"
        etag = first.headers["etag"]
        assert first.headers["cache-control"] == "no-cache" and etag.startswith('"')
        again = http.get(url, params=params)
        assert again.status_code == 200 and again.content == first.content and again.headers["etag"] == etag
        time.sleep(1.2)  # the record read for the figure is stale now: one registry read answers the repeats
        same = http.get(url, params=params, headers={"If-None-Match": etag})
        assert same.status_code == 304 and same.content == b"" and same.headers["etag"] == etag
        other = http.get(url, params=params, headers={"If-None-Match": '"not-this-one"'})
        assert other.status_code == 200 and other.content == first.content
        client.delete(sid)
        assert http.get(url, params=params, headers={"If-None-Match": etag}).status_code == 404


def test_the_status_listener_answers_status_and_nothing_expensive(svc):
    """PGT_STATUS_PORT: status, list, health and ready from the same app on a port (and event
    loop) of their own; figures, exports and writes are 404 there."""
    client = Client(svc.url)
    sid = done(client, variant(6))
    status_url = f"http://127.0.0.1:{svc.env['PGT_STATUS_PORT']}"
    with httpx.Client(base_url=status_url, timeout=30) as http:
        assert http.get("/health").json() == {"status": "ok"}
        assert http.get("/ready").status_code == 200
        assert http.get(f"/studies/{sid}").json() == httpx.get(f"{svc.url}/studies/{sid}", timeout=30).json()
        assert sid in {s["id"] for s in http.get("/studies").json()["items"]}
        for path in (f"/studies/{sid}/basin?value=4.1&format=png", f"/studies/{sid}/export", "/parameters", "/"):
            assert http.get(path).status_code == 404, path
        assert http.post("/studies", json={"spec": SMALL_SPEC}).status_code == 404



# a study that runs for a while on the two workers (8 blocks, 5x the transient of SMALL)
LONGER = {**SMALL_SPEC, "scan": {"name": "omega", "values": [3.9, 3.8, 3.7, 3.6]},
          "integration": {**SMALL_SPEC["integration"], "n_transient": 300}}


def _timeless(status: dict) -> dict:
    """A status without what changes from one instant to the next: the progress the
    orchestrator writes (compared apart), a stale lease's age, the compilation's elapsed time."""
    out = {k: v for k, v in status.items() if k != "progress"}
    if "stale" in out:
        out["stale"] = {k: v for k, v in out["stale"].items() if k != "seconds"}
    if "kernels" in out:
        out["kernels"] = {k: v for k, v in out["kernels"].items() if k != "elapsed_seconds"}
    return out


@pytest.mark.slow  # a study watched on both ports, 55 s at load average 12: `make test-slow`
def test_the_status_listener_shows_what_the_service_shows_running_and_done(svc):
    """The listener is a process of its own that reads the registry itself: status and list
    on both ports are the same for a running study and a finished one. Each listener answer
    is taken between two of the service's: it equals one of them but for the progress, which
    lies between theirs."""
    client = Client(svc.url)
    sid = client.submit(LONGER)
    status_url = f"http://127.0.0.1:{svc.env['PGT_STATUS_PORT']}"
    seen: set[str] = set()
    with httpx.Client(base_url=svc.url, timeout=30) as main, httpx.Client(base_url=status_url, timeout=30) as side:
        for _ in range(1200):  # bounded: ~4 min at most
            before = main.get(f"/studies/{sid}").json()
            there = side.get(f"/studies/{sid}").json()
            after = main.get(f"/studies/{sid}").json()
            assert _timeless(there) in (_timeless(before), _timeless(after)), (before, there, after)
            cells = [s["progress"]["cells_done"] for s in (before, there, after)]
            assert cells == sorted(cells), cells
            if there["state"] == "running" and there["progress"]["cells_done"]:
                seen.add("computing")
            lists = main.get("/studies").json(), side.get("/studies").json(), main.get("/studies").json()
            items = [{i["id"]: _timeless(i) for i in listed["items"]} for listed in lists]
            assert lists[1]["total"] in (lists[0]["total"], lists[2]["total"])
            assert items[1][sid] in (items[0][sid], items[2][sid])
            if before["state"] == after["state"] == "done":
                break
            time.sleep(0.2)
        assert after["state"] == "done", after
        assert "computing" in seen, "the study was never seen running with progress: make it longer"
        # finished: nothing changes any more, every field is the same (progress included)
        assert side.get(f"/studies/{sid}").json() == main.get(f"/studies/{sid}").json()
        assert side.get("/studies").json() == main.get("/studies").json()
        ready = [r.json() for r in (main.get("/ready"), side.get("/ready"))]
        assert _timeless(ready[1]) == _timeless(ready[0])

# -- 3. verify sees every damage, and resume repairs it ----------------------------------------------
def _truncate_root(store: Path) -> None:
    meta = store / "zarr.json"
    meta.write_bytes(meta.read_bytes()[:100])


def _drop_block(store: Path) -> None:
    (store / "progress" / "1.0.0").unlink()
    for var in ("poincare", "dsr", "motion", "period", "final_state", "label"):
        shutil.rmtree(store / var / "c" / "1" / "0" / "0", ignore_errors=True)
        (store / var / "c" / "1" / "0" / "0").unlink(missing_ok=True)


def _flip(key: str):
    def damage(store: Path) -> None:
        path = store / key
        data = bytearray(path.read_bytes())
        data[len(data) // 2] ^= 0x10
        path.write_bytes(bytes(data))
    return damage


DAMAGE = {"block and marker deleted": _drop_block, "a bit of a label chunk": _flip("label/c/2/0/0"),
          "a bit of attractor_fraction": _flip("attractor_fraction/c/0"), "root zarr.json truncated": _truncate_root}
DAMAGES = list(DAMAGE)
# the two flipped bits through the service's resume (a study each, ~10 s): `make test-slow`;
# the HTTP resume stays in make test with the other two damages
SLOW_DAMAGES = {"a bit of a label chunk", "a bit of attractor_fraction"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_DAMAGES else n for n in DAMAGES])
def test_resume_repairs_what_verify_flags(svc, name):
    client = Client(svc.url)
    sid = done(client, variant(3 + DAMAGES.index(name)))
    store = svc.data / "studies" / f"{sid}.zarr"
    before = {q: httpx.get(f"{svc.url}/studies/{sid}/{q}", timeout=60).json() for q in ("dsr", "fractions")}
    assert httpx.post(f"{svc.url}/studies/{sid}/resume").status_code == 409  # clean: nothing to do
    DAMAGE[name](store)
    report = StudyStore(str(store)).verify()
    assert not report.clean, (name, report.summary())
    r = httpx.post(f"{svc.url}/studies/{sid}/resume", timeout=60)
    assert r.status_code == 202, (name, r.text)
    final = client.wait(sid, timeout=240, progress=False)
    assert final["state"] == "done", final
    after = {q: httpx.get(f"{svc.url}/studies/{sid}/{q}", timeout=60).json() for q in ("dsr", "fractions")}
    assert after == before, name
    assert StudyStore(str(store)).verify().clean


# -- 4. no 5xx, no tracebacks ------------------------------------------------------------------------
def test_nested_text_odd_keys_and_a_tiny_omega_are_4xx_and_the_connection_survives(svc):
    sid = done(Client(svc.url), variant(8))
    with httpx.Client(base_url=svc.url, timeout=60) as http:
        cases = [("post", "/studies/text", {"content": "a: " + "[" * 20000 + "]" * 20000 + "\n",
                                            "headers": {"Content-Type": "text/plain"}}),
                 ("post", "/studies/text", {"content": "".join(" " * i + f"k{i}:\n" for i in range(1000)) + "x: 1\n",
                                            "headers": {"Content-Type": "text/plain"}}),
                 ("post", "/studies", {"content": '{"spec": ' + "[" * 100000 + "]" * 100000 + "}",
                                       "headers": {"Content-Type": "application/json"}}),
                 ("get", f"/studies/{sid}/zarr/%00", {}),
                 ("get", f"/studies/{sid}/zarr/" + "a" * 300, {}),
                 ("get", f"/studies/{sid}/zarr/label/" + "\u00e9" * 130, {}),
                 ("post", "/studies", {"json": {"spec": {**SMALL_SPEC, "scan": {"name": "omega",
                                                                                 "values": [1e-20, 4.4]}}}})]
        for method, path, kw in cases:
            r = getattr(http, method)(path, **kw)
            assert 400 <= r.status_code < 500, (path[:60], r.status_code, r.text[:300])
            assert http.get("/health").status_code == 200  # the same keep-alive connection
        tiny = http.post("/studies", json={"spec": {**SMALL_SPEC, "scan": {"name": "omega", "values": [1e-20]}}})
        assert tiny.status_code == 422 and tiny.json()["detail"][0]["loc"][:4] == ["body", "spec", "scan", "values"]
        assert "omega >=" in tiny.json()["detail"][0]["msg"]


def test_the_same_idempotency_key_with_another_priority_is_409(svc):
    spec = variant(9)
    key = f"prio-{time.time_ns()}"
    first = httpx.post(f"{svc.url}/studies", json={"spec": spec, "priority": 0}, headers={"Idempotency-Key": key})
    assert first.status_code == 202
    same = httpx.post(f"{svc.url}/studies", json={"spec": spec, "priority": 0}, headers={"Idempotency-Key": key})
    assert same.status_code == 200 and same.json()["id"] == first.json()["id"]
    other = httpx.post(f"{svc.url}/studies", json={"spec": spec, "priority": 5}, headers={"Idempotency-Key": key})
    assert other.status_code == 409 and other.json()["study"] == first.json()["id"]
    assert "priority" in other.json()["detail"]


# -- 5. the registry cannot be written: status says it is stale --------------------------------------------
@pytest.mark.slow  # a drill of 20-23 s (the registry's write lock held past a study's lease)
def test_status_says_stale_while_the_registry_cannot_be_written(svc):
    client = Client(svc.url)
    spec = {**variant(10), "integration": {"n_transient": 600, "n_record": 16, "steps_per_period": 256,
                                           "early_stop": False}}
    sid = client.submit(spec)
    wait_for(lambda: client.status(sid)["state"] == "running", 120, "running")
    lock = sqlite3.connect(svc.data / "registry.db", timeout=5, isolation_level=None)
    lock.execute("BEGIN IMMEDIATE")  # holds the write lock: every write of the service waits, then fails
    try:
        st = wait_for(lambda: (s := client.status(sid)).get("stale") and s, 30, "a stale sign")
        assert st["state"] == "running" and st["stale"]["seconds"] >= 0 and "lease" in st["stale"]["detail"]
        time.sleep(1.5)
        later = client.status(sid)  # reads still answer; the sign grows, the progress stands still
        assert later["stale"]["seconds"] >= st["stale"]["seconds"] + 1
        assert later["progress"]["cells_done"] == st["progress"]["cells_done"]
    finally:
        lock.execute("ROLLBACK")
        lock.close()
    final = client.wait(sid, timeout=300, progress=False)
    assert final["state"] == "done" and "stale" not in client.status(sid)


# -- /ready while an external scheduler dies --------------------------------------------------------------
@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_ready_never_500_while_the_scheduler_dies(tmp_path):
    sched = Scheduler().start()
    worker = sched.worker()
    svc = Service(tmp_path, {"PGT_SCHEDULER": sched.address})
    codes: list[int] = []
    try:
        svc.start()
        stop = threading.Event()

        def hammer() -> None:
            with httpx.Client(base_url=svc.url, timeout=10) as http:
                for _ in range(400):  # bounded in count and by the event
                    if stop.is_set():
                        return
                    codes.append(http.get("/ready").status_code)
                    time.sleep(0.01)

        threads = [threading.Thread(target=hammer) for _ in range(4)]
        for t in threads:
            t.start()
        time.sleep(1.0)
        kill(sched.proc)
        kill(worker)
        wait_for(lambda: 503 in codes, 20, "/ready 503")
        stop.set()
        for t in threads:
            t.join(timeout=30)
    finally:
        svc.stop()
        kill(sched.proc)
        kill(worker)
    assert set(codes) <= {200, 503} and 200 in codes and 503 in codes, sorted(set(codes))
    print(f"/ready: {len(codes)} answers while the scheduler died: {sorted(set(codes))}")
