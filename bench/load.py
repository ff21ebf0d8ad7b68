"""Load isolation: status latency idle, under clients drawing distinct PNGs, and under clients
fetching one cached PNG, on one service process.

Starts the service on 127.0.0.1 (own data directory, LocalCluster of one worker, the status
listener on a port of its own), computes a small study, then measures GET /studies/{id}
latency, sampled by monitor processes of their own (one on the status listener, one on the
service's port; a thread of this process, sharing its GIL with the clients, for comparison)
  1. idle (no other request),
  2. while --concurrency clients each ask for basin PNGs no one asked for before (a distinct
     (value, dpi) every request: every one is drawn in the render processes),
  3. while --concurrency clients ask for one PNG that is cached,
  4. the same with If-None-Match (what a browser does with the ETag): 304s.
Bounded: at most --requests PNG requests (distinct) / --cached-requests (cached) and --seconds
/ --cached-seconds of load per phase, idle sampled for --idle-seconds; it stops by itself.
Prints p50/p99 of each, with its sample count, and the p99 ratio to idle; goal: status p99
under load within 10x of idle, no errors. The phases are bounded in seconds rather than in
requests so that every p99 rests on hundreds of samples (~70 a second): 100 idle samples
made the idle p99 their maximum, and 2,000 cached requests (3 s at ~650/s) gave ~120
samples, whose p99 is the second-worst.

    .venv/bin/python bench/load.py [--concurrency 40] [--requests 200] [--cached-requests 20000] [--seconds 60]
        [--cached-seconds 60] [--idle-seconds 10]
"""

from __future__ import annotations

import argparse
import itertools
import multiprocessing
import os
import threading
import time

import httpx
from service_process import computed_study, free_port, running_service

SPEC = {
    "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
    "scan": {"name": "omega", "values": [4.4, 4.3, 4.2]},
    "grid": {"x": {"coord": "x_s", "num": 6}, "y": {"coord": "v_s", "num": 4}},
    "integration": {"n_transient": 60, "n_record": 16, "steps_per_period": 128},
    "store": {"chunk_scan": 1, "chunk_x": 3, "chunk_y": 4},
}
VALUES = (4.4, 4.3, 4.2)


def _pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] * 1e3 if xs else float("nan")


def _status_samples(http: httpx.Client, sid: str, stop: threading.Event, limit: int, out: list, errors: list) -> None:
    for _ in range(limit):
        if stop.is_set():
            return
        t = time.perf_counter()
        try:
            code = http.get(f"/studies/{sid}").status_code
        except httpx.HTTPError:
            code = -1
        out.append(time.perf_counter() - t)
        if code != 200:
            errors.append(code)
        time.sleep(0.01)


def _monitor(url: str, sid: str, stop, limit: int, results) -> None:
    """Status sampled from a process of its own, as an operator's monitor asks: sampled from
    a thread of the load process it also measured the 40 clients' hold on that process's GIL.
    Each sample with its start (CLOCK_MONOTONIC, one clock for all processes)."""
    out: list[tuple[float, float, int]] = []
    with httpx.Client(base_url=url, timeout=120) as http:
        for _ in range(limit):
            if stop.is_set():
                break
            t, start = time.perf_counter(), time.monotonic()
            try:
                code = http.get(f"/studies/{sid}").status_code
            except httpx.HTTPError:
                code = -1
            out.append((start, time.perf_counter() - t, code))
            time.sleep(0.01)
    results.put(out)


class Monitor:
    """A status-sampling process (spawned: no threads or sockets of this one inherited)."""

    def __init__(self, url: str, sid: str, limit: int = 100_000) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.stop, self.results = ctx.Event(), ctx.Queue()
        self.proc = ctx.Process(target=_monitor, args=(url, sid, self.stop, limit, self.results), daemon=True)
        self.proc.start()

    def finish(self, since: float = 0.0, until: float = float("inf"), seconds: float = 60,
               stop: bool = True) -> tuple[list[float], list[int]]:
        """Latencies and error codes of the samples started in [since, until] (with `stop`
        False: once it has taken its `limit` samples)."""
        if stop:
            self.stop.set()
        samples = self.results.get(timeout=seconds)
        self.proc.join(timeout=seconds)
        kept = [(lat, code) for start, lat, code in samples if since <= start <= until]
        return [lat for lat, _ in kept], [code for _, code in kept if code != 200]


def _phase(url: str, status_url: str, sid: str, concurrency: int, budget: int, seconds: float, next_params,
           headers: dict | None = None) -> dict:
    """`concurrency` clients sending basin PNG requests (params from next_params()) until
    `budget` requests or `seconds` are spent, status sampled meanwhile by a monitor process
    on the status listener and one on the service's port (and, for comparison, by a thread
    of this process)."""
    stop = threading.Event()
    lat: list[float] = []
    codes: dict[int, int] = {}
    left = [budget]
    lock = threading.Lock()

    def client() -> None:
        with httpx.Client(base_url=url, timeout=300, headers=headers) as h:
            while not stop.is_set():
                with lock:
                    if left[0] <= 0:
                        return
                    left[0] -= 1
                    params = next_params()
                t = time.perf_counter()
                try:
                    code = h.get(f"/studies/{sid}/basin", params=params).status_code
                except httpx.HTTPError:
                    code = -1
                with lock:
                    lat.append(time.perf_counter() - t)
                    codes[code] = codes.get(code, 0) + 1

    monitor, main_monitor = Monitor(status_url, sid), Monitor(url, sid)
    time.sleep(3)  # the monitor's interpreter started: only samples begun under load count
    local: list[float] = []
    local_errors: list[int] = []
    workers = [threading.Thread(target=client) for _ in range(concurrency)]
    t0 = time.monotonic()
    for w in workers:
        w.start()
    with httpx.Client(base_url=url, timeout=120) as http:
        sampler = threading.Thread(target=_status_samples, args=(http, sid, stop, 100_000, local, local_errors))
        sampler.start()
        for w in workers:
            w.join(timeout=max(0.1, seconds - (time.monotonic() - t0)))
        stop.set()
        for w in workers:
            w.join(timeout=300)
        sampler.join(timeout=60)
    end = time.monotonic()
    status, errors = monitor.finish(t0, end)
    main, main_errors = main_monitor.finish(t0, end)
    return {"status": status, "main": main, "errors": errors + main_errors + local_errors, "local": local, "png": lat,
            "codes": dict(sorted(codes.items())), "took": end - t0}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--concurrency", type=int, default=40)
    ap.add_argument("--requests", type=int, default=200, help="distinct PNG requests at most")
    ap.add_argument("--cached-requests", type=int, default=20000, help="cached PNG requests at most")
    ap.add_argument("--seconds", type=float, default=60, help="each load phase at most")
    ap.add_argument("--cached-seconds", type=float, default=None, help="each cached phase at most (default: --seconds)")
    ap.add_argument("--idle", type=int, default=100_000, help="status requests idle at most")
    ap.add_argument("--idle-seconds", type=float, default=10, help="how long status is sampled idle")
    args = ap.parse_args()
    cached_seconds = args.seconds if args.cached_seconds is None else args.cached_seconds
    status_port = free_port()
    status_url = f"http://127.0.0.1:{status_port}"
    with running_service("pgt-load-", {"PGT_STATUS_PORT": str(status_port)}) as (_, url):
        with httpx.Client(base_url=url, timeout=120) as http:
            sid = computed_study(http, SPEC)
            cached = {"value": 4.4, "format": "png", "dpi": 150}
            assert http.get(f"/studies/{sid}/basin", params=cached).status_code == 200  # pool warm, PNG cached
            etag = http.get(f"/studies/{sid}/basin", params=cached).headers.get("etag")
        # both ports sampled at once, as under load: each monitor's interpreter started first
        monitor, main_monitor = Monitor(status_url, sid, limit=args.idle), Monitor(url, sid, limit=args.idle)
        time.sleep(3)
        t0 = time.monotonic()
        time.sleep(args.idle_seconds)
        end = time.monotonic()
        idle, idle_err = monitor.finish(t0, end)
        idle_main, idle_main_err = main_monitor.finish(t0, end)
        idle_err += idle_main_err

        fresh = itertools.product(range(50, 601), VALUES)  # 1653 (dpi, value) pairs: never the same PNG twice
        distinct = _phase(url, status_url, sid, args.concurrency, args.requests, args.seconds,
                          lambda: dict(zip(("dpi", "value"), next(fresh)), format="png"))
        same = _phase(url, status_url, sid, args.concurrency, args.cached_requests, cached_seconds, lambda: cached)
        # what a browser or an HTTP cache does with the ETag: asks again with If-None-Match, gets 304
        revalidated = _phase(url, status_url, sid, args.concurrency, args.cached_requests, cached_seconds, lambda: cached,
                             headers={"If-None-Match": etag} if etag else None)
        with httpx.Client(base_url=url, timeout=30) as http:
            health = http.get("/health").status_code
        base, base_main = max(_pct(idle, 0.99), 1e-9), max(_pct(idle_main, 0.99), 1e-9)
        phases = ((f"{args.concurrency} clients, distinct PNGs", distinct),
                  (f"{args.concurrency} clients, one cached PNG", same),
                  (f"{args.concurrency} clients, If-None-Match", revalidated))
        print("status sampled by a monitor process of its own on the status listener (PGT_STATUS_PORT):")
        print(f"status idle:                      p50 {_pct(idle, 0.5):7.1f} ms  p99 {_pct(idle, 0.99):7.1f} ms  "
              f"max {_pct(idle, 1.0):7.1f} ms  "
              f"({len(idle)} requests, {len(idle_err)} errors; on the service's port p50 {_pct(idle_main, 0.5):.1f}"
              f" ms p99 {_pct(idle_main, 0.99):.1f} ms)")
        for name, ph in phases:
            print(f"status, {name:28s} p50 {_pct(ph['status'], 0.5):7.1f} ms  p99 {_pct(ph['status'], 0.99):7.1f} ms"
                  f"  max {_pct(ph['status'], 1.0):7.1f} ms  ({len(ph['status'])} requests, {len(ph['errors'])} errors;"
                  f" p99 {_pct(ph['status'], 0.99) / base:.1f}x idle, goal <= 10x)")
            print(f"  PNG: {sum(ph['codes'].values())} requests in {ph['took']:.1f} s, codes {ph['codes']}, "
                  f"p50 {_pct(ph['png'], 0.5):.0f} ms p99 {_pct(ph['png'], 0.99):.0f} ms")
            print(f"  status on the service's port (monitor process): p50 {_pct(ph['main'], 0.5):.1f} ms p99 "
                  f"{_pct(ph['main'], 0.99):.1f} ms ({len(ph['main'])}; p99 {_pct(ph['main'], 0.99) / base_main:.1f}x its idle)")
            print(f"  status sampled by a thread of the load process (its GIL shared with the clients): "
                  f"p50 {_pct(ph['local'], 0.5):.1f} ms p99 {_pct(ph['local'], 0.99):.1f} ms ({len(ph['local'])})")
        print(f"health after load: {health}; load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
        errors = len(idle_err) + sum(len(ph["errors"]) for _, ph in phases) \
            + sum(n for _, ph in phases for c, n in ph["codes"].items() if c not in (200, 304, 503))
        ok = distinct["codes"].get(200, 0) > 0 and same["codes"].get(200, 0) > 0 \
            and (etag is None or revalidated["codes"].get(304, 0) > 0)
        return 0 if errors == 0 and ok and health == 200 else 1


if __name__ == "__main__":
    raise SystemExit(main())
