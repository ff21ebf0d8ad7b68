"""Load isolation: status latency idle vs under PNG load, on one service process.

Starts the service on 127.0.0.1 (own data directory, LocalCluster), computes a small study,
then measures GET /studies/{id} latency alone and while PNG requests (basin maps, cached
after the first; phase portraits at new initial values, each one integrated and rendered)
run concurrently. Bounded: at most --requests PNG requests and --seconds of load; it stops
by itself. Prints p50/p99 and the ratio; goal: status p99 under load within 10x of idle,
no errors.

    .venv/bin/python bench/load.py [--concurrency 16] [--requests 300] [--seconds 60]
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
SPEC = {
    "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
    "scan": {"name": "omega", "values": [4.4, 4.3, 4.2]},
    "grid": {"x": {"coord": "x_s", "num": 6}, "y": {"coord": "v_s", "num": 4}},
    "integration": {"n_transient": 60, "n_record": 16, "steps_per_period": 128},
    "store": {"chunk_scan": 1, "chunk_x": 3, "chunk_y": 4},
}


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] * 1e3 if xs else float("nan")


def _status_samples(http: httpx.Client, sid: str, stop: threading.Event, limit: int, out: list, errors: list) -> None:
    for _ in range(limit):
        if stop.is_set():
            return
        t = time.perf_counter()
        r = http.get(f"/studies/{sid}")
        out.append(time.perf_counter() - t)
        if r.status_code != 200:
            errors.append(r.status_code)
        time.sleep(0.01)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--concurrency", type=int, default=16)
    ap.add_argument("--requests", type=int, default=300, help="PNG requests at most")
    ap.add_argument("--seconds", type=float, default=60, help="load phase at most")
    ap.add_argument("--idle", type=int, default=200, help="status requests idle")
    args = ap.parse_args()
    data = Path(tempfile.mkdtemp(prefix="pgt-load-"))
    port = _port()
    url = f"http://127.0.0.1:{port}"
    proc = subprocess.Popen([sys.executable, "-m", "service", "--port", str(port)], cwd=ROOT,
                            env={**os.environ, "PGT_DATA_ROOT": str(data), "PGT_WORKERS": "1"},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        with httpx.Client(base_url=url, timeout=120) as http:
            deadline = time.monotonic() + 180
            while time.monotonic() < deadline:
                try:
                    if http.get("/ready", timeout=3).status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                time.sleep(0.3)
            sid = http.post("/studies", json={"spec": SPEC}).json()["id"]
            while time.monotonic() < deadline and http.get(f"/studies/{sid}").json()["state"] != "done":
                time.sleep(0.3)
            assert http.get(f"/studies/{sid}").json()["state"] == "done", "study did not finish"
            http.get(f"/studies/{sid}/basin", params={"value": 4.4, "format": "png"})  # render pool warm
            idle: list[float] = []
            idle_err: list[int] = []
            _status_samples(http, sid, threading.Event(), args.idle, idle, idle_err)

        stop = threading.Event()
        png_lat: list[float] = []
        png_codes: dict[int, int] = {}
        budget = [args.requests]
        lock = threading.Lock()

        def png_worker(seed: int) -> None:
            rnd = random.Random(seed)
            with httpx.Client(base_url=url, timeout=300) as h:
                while not stop.is_set():
                    with lock:
                        if budget[0] <= 0:
                            return
                        budget[0] -= 1
                    if rnd.random() < 0.5:
                        path, params = "basin", {"value": rnd.choice([4.4, 4.3, 4.2]), "format": "png"}
                    else:
                        path, params = "trajectory", {"scan": 4.4, "x": round(rnd.uniform(-3, 3), 3),
                                                      "y": 0.0, "periods": 8, "format": "png"}
                    t = time.perf_counter()
                    try:
                        code = h.get(f"/studies/{sid}/{path}", params=params).status_code
                    except httpx.HTTPError:
                        code = -1
                    png_lat.append(time.perf_counter() - t)
                    with lock:
                        png_codes[code] = png_codes.get(code, 0) + 1

        loaded: list[float] = []
        loaded_err: list[int] = []
        workers = [threading.Thread(target=png_worker, args=(i,)) for i in range(args.concurrency)]
        t0 = time.monotonic()
        for w in workers:
            w.start()
        with httpx.Client(base_url=url, timeout=120) as http:
            sampler = threading.Thread(target=_status_samples, args=(http, sid, stop, 100_000, loaded, loaded_err))
            sampler.start()
            for w in workers:
                w.join(timeout=max(0.1, args.seconds - (time.monotonic() - t0)))
            stop.set()
            for w in workers:
                w.join(timeout=300)
            sampler.join(timeout=60)
        took = time.monotonic() - t0
        with httpx.Client(base_url=url, timeout=30) as http:
            health = http.get("/health").status_code
        ok = png_codes.get(200, 0)
        print(f"status idle:       p50 {_pct(idle, 0.5):7.1f} ms  p99 {_pct(idle, 0.99):7.1f} ms  ({len(idle)} requests)")
        print(f"status under load: p50 {_pct(loaded, 0.5):7.1f} ms  p99 {_pct(loaded, 0.99):7.1f} ms  "
              f"({len(loaded)} requests, {len(loaded_err)} errors)")
        print(f"p99 ratio load/idle: {_pct(loaded, 0.99) / max(_pct(idle, 0.99), 1e-9):.1f}x (goal <= 10x)")
        print(f"PNG: {sum(png_codes.values())} requests in {took:.1f} s at concurrency {args.concurrency}, "
              f"codes {dict(sorted(png_codes.items()))}, p50 {_pct(png_lat, 0.5):.0f} ms p99 {_pct(png_lat, 0.99):.0f} ms")
        print(f"health after load: {health}")
        errors = len(idle_err) + len(loaded_err) + sum(n for c, n in png_codes.items() if c not in (200, 503))
        return 0 if errors == 0 and ok > 0 and health == 200 else 1
    finally:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=40)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


if __name__ == "__main__":
    raise SystemExit(main())
