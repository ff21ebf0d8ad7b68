"""Soak with faults (issue 30, item 6): one large study through the service while clients
poll, with workers SIGKILLed, the scheduler restarted and the service SIGTERMed and started
again; it must end done, bit-identical to an uninterrupted run, with status p99 within 10x
of idle and the service's RSS flat. A bench, not a test: it prints what it measured.

Topology as docker-compose.yml's, as local processes on 127.0.0.1: certificates from
`python -m service.tls`, a TLS scheduler, --workers TLS workers (restarted when they exit,
as compose's `restart: unless-stopped` does), the service with PGT_SCHEDULER=tls://...
and a token. Bounded: at most --hours of soak, --clients client processes, each request
with a timeout; it stops by itself and ends every process it started.

    .venv/bin/python bench/soak.py [--cells 50000] [--clients 10] [--kill-every 180] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import queue
import random
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import psutil
import zarr

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
TOKEN = "soak-" + "0123456789abcdefghij"
HEADERS = {"Authorization": f"Bearer {TOKEN}"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def spec_of(cells: int) -> dict:
    """Fig. 17's case at ten omegas on a square grid of at least `cells` cells in all."""
    side = int(np.ceil(np.sqrt(cells / 10)))
    return {"name": "soak", "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
            "scan": {"name": "omega", "values": [round(4.4 - 0.05 * k, 4) for k in range(10)]},
            "grid": {"x": {"coord": "x_s", "num": side}, "y": {"coord": "v_s", "num": side}},
            "integration": {"n_transient": 60, "n_record": 16, "steps_per_period": 128},
            "store": {"chunk_scan": 1, "chunk_x": 16, "chunk_y": 16}}


def spawn(args: list[str], env: dict | None = None, log: Path | None = None) -> subprocess.Popen:
    out = open(log, "ab") if log else subprocess.DEVNULL
    return subprocess.Popen(args, cwd=ROOT, env={**os.environ, **(env or {})}, stdout=out, stderr=out,
                            start_new_session=True)


def end(proc: subprocess.Popen | None, sig: int = signal.SIGKILL, wait: float = 40) -> None:
    if proc is None:
        return
    try:
        os.killpg(proc.pid, sig)
        proc.wait(timeout=wait)
    except ProcessLookupError:
        pass
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


class Cluster:
    """The TLS scheduler and its workers; workers that exit are started again."""

    def __init__(self, folder: Path, workers: int) -> None:
        self.folder, self.n = folder, workers
        subprocess.run([sys.executable, "-m", "service.tls", str(folder / "certs")], cwd=ROOT, check=True,
                       capture_output=True)
        self.port = free_port()
        self.address = f"tls://127.0.0.1:{self.port}"
        c = folder / "certs"
        self.tls = ["--tls-ca-file", str(c / "cluster.pem"), "--tls-cert", str(c / "cluster.pem"),
                    "--tls-key", str(c / "cluster.key")]
        self.env = {"PGT_TLS_CA_FILE": str(c / "cluster.pem"), "PGT_TLS_CERT": str(c / "cluster.pem"),
                    "PGT_TLS_KEY": str(c / "cluster.key")}
        self.scheduler: subprocess.Popen | None = None
        self.workers: list[subprocess.Popen] = []
        self.worker_kills = self.worker_restarts = 0
        self._stop = threading.Event()
        self._lock = threading.Lock()

    def start_scheduler(self) -> None:
        self.scheduler = spawn([str(BIN / "dask"), "scheduler", "--protocol", "tls", "--host", "127.0.0.1",
                                "--port", str(self.port), "--dashboard-address", "127.0.0.1:0", "--no-show",
                                *self.tls], log=self.folder / "scheduler.log")
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=1).close()
                return
            except OSError:
                time.sleep(0.3)
        raise RuntimeError("the scheduler did not start")

    def _worker(self) -> subprocess.Popen:
        return spawn([str(BIN / "dask"), "worker", self.address, "--nworkers", "1", "--nthreads", "1", "--host",
                      "127.0.0.1", "--no-dashboard", *self.tls], log=self.folder / "workers.log")

    def start(self) -> None:
        self.start_scheduler()
        self.workers = [self._worker() for _ in range(self.n)]
        threading.Thread(target=self._supervise, daemon=True).start()

    def _supervise(self) -> None:
        while not self._stop.wait(2.0):
            with self._lock:
                for i, w in enumerate(self.workers):
                    if w.poll() is not None:
                        self.workers[i] = self._worker()
                        self.worker_restarts += 1

    def kill_a_worker(self) -> None:
        """SIGKILL the worker process itself (its nanny's child), as the OOM killer would."""
        with self._lock:
            procs = [psutil.Process(w.pid) for w in self.workers if w.poll() is None]
        targets = [c for p in procs for c in p.children(recursive=True)] or procs
        if targets:
            random.choice(targets).kill()
            self.worker_kills += 1

    def restart_scheduler(self) -> None:
        end(self.scheduler)
        time.sleep(2)
        self.start_scheduler()

    def stop(self) -> None:
        self._stop.set()
        with self._lock:
            for w in self.workers:
                end(w)
        end(self.scheduler)


class Service:
    def __init__(self, folder: Path, env: dict) -> None:
        self.folder, self.port = folder, free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.env = {"PGT_DATA_ROOT": str(folder / "data"), "PGT_API_TOKEN": TOKEN, **env}
        self.proc: subprocess.Popen | None = None

    def start(self) -> None:
        self.proc = spawn([sys.executable, "-m", "service", "--port", str(self.port)], self.env,
                          log=self.folder / "service.log")
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.url}/ready", timeout=3).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.5)
        raise RuntimeError("the service did not get ready")

    def sigterm(self) -> None:
        os.kill(self.proc.pid, signal.SIGTERM)  # the main PID, as docker stop does
        self.proc.wait(timeout=60)

    def rss(self) -> int:
        try:
            return psutil.Process(self.proc.pid).memory_info().rss
        except psutil.Error:
            return 0


def client(url: str, sid: str, seconds: float, out: "multiprocessing.Queue[tuple]", status_only: bool) -> None:
    """One polling client: status, or status and figures in turn, until `seconds` have passed
    or the study is done; sends (kind, latency or None, time) per request."""
    end_at = time.monotonic() + seconds
    figures = ["bifurcation?format=png", "dsr?format=png", "basin?value=4.4&format=png", "attractors"]
    with httpx.Client(base_url=url, headers=HEADERS, timeout=30) as http:
        i = 0
        while time.monotonic() < end_at:
            path = f"/studies/{sid}" if status_only or i % 2 == 0 else f"/studies/{sid}/{figures[i // 2 % 4]}"
            kind = "status" if path == f"/studies/{sid}" else "figure"
            t = time.perf_counter()
            try:
                r = http.get(path)
                latency = time.perf_counter() - t
                out.put((kind, latency if r.status_code < 500 else None, time.time(), r.status_code))
                if kind == "status" and r.json().get("state") == "done":
                    return
            except (httpx.HTTPError, ValueError):
                out.put((kind, None, time.time(), -1))
                time.sleep(1.0)  # the service is restarting
            i += 1
            time.sleep(0.2 if status_only else 0.5)


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] * 1e3 if xs else float("nan")


def identical(a: str, b: str) -> list[str]:
    """The arrays that differ between two stores (bit for bit, NaN where NaN)."""
    ga, gb = zarr.open_group(a, mode="r"), zarr.open_group(b, mode="r")
    names_a, names_b = {k for k, _ in ga.arrays()}, {k for k, _ in gb.arrays()}
    differ = sorted(names_a ^ names_b)
    for name in sorted(names_a & names_b):
        x, y = ga[name][...], gb[name][...]
        if x.dtype != y.dtype or x.shape != y.shape:
            differ.append(name)
        elif x.dtype.kind == "f":
            if not np.array_equal(x.view(f"u{x.dtype.itemsize}"), y.view(f"u{y.dtype.itemsize}")):
                differ.append(name)
        elif not np.array_equal(x, y):
            differ.append(name)
    return differ


def _arguments() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cells", type=int, default=50_000)
    p.add_argument("--clients", type=int, default=10)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--kill-every", type=float, default=180.0, help="seconds between worker SIGKILLs")
    p.add_argument("--hours", type=float, default=12.0, help="give up after this long")
    p.add_argument("--no-reference", action="store_true", help="skip the uninterrupted run (no bit comparison)")
    return p.parse_args()


def _idle(svc: Service, spec: dict) -> tuple[str, list[float]]:
    """Submit the study; idle: the status latency of the queued study with nothing else asking
    (one client, 20 s)."""
    with httpx.Client(base_url=svc.url, headers=HEADERS, timeout=30) as http:
        sid = http.post("/studies", json={"spec": spec}).json()["id"]
        idle = []
        for _ in range(100):
            t = time.perf_counter()
            http.get(f"/studies/{sid}")
            idle.append(time.perf_counter() - t)
            time.sleep(0.2)
    return sid, idle


def _drain(clients: list[multiprocessing.Process], results: "multiprocessing.Queue[tuple]") -> list[tuple]:
    """Every sample the clients put, read while they end and after."""
    # drain while they end: a process that put into a queue exits only once its items
    # are read (joining first deadlocks on a full pipe)
    samples = []
    drain_until = time.monotonic() + 120
    while any(c.is_alive() for c in clients) and time.monotonic() < drain_until:
        try:
            samples.append(results.get(timeout=0.5))
        except queue.Empty:
            pass
    while True:
        try:
            samples.append(results.get(timeout=0.5))
        except queue.Empty:
            break
    return samples


def _verdict(samples: list[tuple], idle: list[float], rss: list[tuple[float, int]], state: str, n_cells: int,
             soak_seconds: float, cluster: Cluster, scheduler_restarted: bool, service_restarted: bool) -> dict:
    """The soak's numbers: latencies against idle, failed requests, restarts, the service's memory."""
    status = [s[1] for s in samples if s[0] == "status" and s[1] is not None]
    failed = [s for s in samples if s[1] is None]
    server_errors = sorted({s[3] for s in samples if s[3] >= 500})
    unreachable = [s for s in samples if s[3] == -1]
    verdict = {"state": state, "cells": n_cells, "seconds": round(soak_seconds, 1),
               "idle_p50_ms": round(pct(idle, 0.5), 2), "idle_p99_ms": round(pct(idle, 0.99), 2),
               "status_p50_ms": round(pct(status, 0.5), 2), "status_p99_ms": round(pct(status, 0.99), 2),
               "p99_ratio": round(pct(status, 0.99) / pct(idle, 0.99), 2), "requests": len(samples),
               "failed_requests": len(failed), "unreachable_requests": len(unreachable),
               "server_error_requests": len(failed) - len(unreachable), "server_error_codes": server_errors,
               "worker_kills": cluster.worker_kills,
               "worker_restarts": cluster.worker_restarts, "scheduler_restarted": scheduler_restarted,
               "service_restarted": service_restarted}
    # "throughout": the p99 of every 5-minute window (with >= 100 answers), not only of the whole
    timed = sorted((s[2], s[1]) for s in samples if s[0] == "status" and s[1] is not None)
    if timed:
        windows: dict[int, list[float]] = {}
        for when, latency in timed:
            windows.setdefault(int((when - timed[0][0]) // 300), []).append(latency)
        ratios = [pct(w, 0.99) / pct(idle, 0.99) for w in windows.values() if len(w) >= 100]
        verdict["p99_ratio_worst_5min"] = round(max(ratios), 2) if ratios else None
        verdict["windows_5min"] = len(ratios)
    if rss:
        quarter = max(1, len(rss) // 4)
        first, last = (statistics.median(r for _, r in part) for part in (rss[:quarter], rss[-quarter:]))
        verdict.update({"rss_first_quarter_mib": round(first / 2**20, 1),
                        "rss_last_quarter_mib": round(last / 2**20, 1),
                        "rss_max_mib": round(max(r for _, r in rss) / 2**20, 1)})
    return verdict


def main() -> int:
    args = _arguments()
    folder = Path(tempfile.mkdtemp(prefix="pgt-soak-"))
    spec = spec_of(args.cells)
    n_cells = 10 * spec["grid"]["x"]["num"] * spec["grid"]["y"]["num"]
    print(f"soak: {n_cells} cells, {args.clients} clients, a worker SIGKILLed every {args.kill_every:.0f} s, "
          f"{args.workers} workers; logs in {folder}", flush=True)
    cluster = Cluster(folder, args.workers)
    svc = Service(folder, {"PGT_SCHEDULER": cluster.address, **cluster.env})
    results: "multiprocessing.Queue[tuple]" = multiprocessing.Queue()
    clients: list[multiprocessing.Process] = []
    rss: list[tuple[float, int]] = []
    events: list[str] = []
    t0 = time.monotonic()
    try:
        cluster.start()
        svc.start()
        sid, idle = _idle(svc, spec)
        seconds = args.hours * 3600
        clients = [multiprocessing.Process(target=client, args=(svc.url, sid, seconds, results, i % 2 == 0),
                                           daemon=True) for i in range(args.clients)]
        for c in clients:
            c.start()
        started = time.monotonic()
        next_kill = started + args.kill_every
        scheduler_restarted = service_restarted = False
        state, done_fraction = "queued", 0.0
        while time.monotonic() - started < seconds:
            time.sleep(5)
            rss.append((time.monotonic() - started, svc.rss()))
            try:
                st = httpx.get(f"{svc.url}/studies/{sid}", headers=HEADERS, timeout=10).json()
                state = st["state"]
                done_fraction = st["progress"]["cells_done"] / max(1, n_cells)
            except (httpx.HTTPError, ValueError, KeyError):
                continue
            if state in ("done", "failed", "cancelled"):
                break
            if time.monotonic() >= next_kill:
                cluster.kill_a_worker()
                events.append(f"{time.monotonic() - started:7.0f} s  worker SIGKILLed ({done_fraction:.0%})")
                next_kill += args.kill_every
            if not scheduler_restarted and done_fraction >= 0.3:
                cluster.restart_scheduler()
                scheduler_restarted = True
                events.append(f"{time.monotonic() - started:7.0f} s  scheduler restarted ({done_fraction:.0%})")
            elif scheduler_restarted and not service_restarted and done_fraction >= 0.6:
                svc.sigterm()
                svc.start()  # the same port: the clients ride it out
                service_restarted = True
                events.append(f"{time.monotonic() - started:7.0f} s  service SIGTERMed and restarted "
                              f"({done_fraction:.0%})")
        soak_seconds = time.monotonic() - started
        samples = _drain(clients, results)
        store = str(folder / "data" / "studies" / f"{sid}.zarr")
        verdict = _verdict(samples, idle, rss, state, n_cells, soak_seconds, cluster, scheduler_restarted,
                           service_restarted)
        if state == "done" and not args.no_reference:
            sys.path.insert(0, str(ROOT))
            from worker.run.campaign import run_study

            reference = str(folder / "reference.zarr")
            t = time.monotonic()
            run_study(reference, spec, n_workers=args.workers)
            verdict["reference_seconds"] = round(time.monotonic() - t, 1)
            verdict["differing_arrays"] = identical(store, reference)
        for line in events:
            print(line)
        print(json.dumps(verdict, indent=1))
        ok = (state == "done" and verdict.get("differing_arrays", []) == [] and verdict["p99_ratio"] <= 10)
        print("soak:", "PASS" if ok else "FAIL", f"(total {time.monotonic() - t0:.0f} s)")
        return 0 if ok else 1
    finally:
        for c in clients:
            if c.is_alive():
                c.terminate()
        if svc.proc is not None:
            end(svc.proc, signal.SIGTERM)
        cluster.stop()


if __name__ == "__main__":
    sys.exit(main())
