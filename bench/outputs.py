"""Bounded outputs: what one long /trajectory request costs the service.

Starts the service on 127.0.0.1 (own data directory, default limits), computes a one-cell
study at 100,000 RK4 steps a period, then asks for its trajectory over 64 and 256 periods
(6.4e6 and 2.56e7 steps, both within PGT_MAX_TRAJECTORY_STEPS) while status is polled.
Prints the answer's size, its time, status latency meanwhile and the peak resident memory
of the service's processes (API, render pool, cluster), sampled every 0.1 s. Bounded in
requests and time; it stops by itself.

    .venv/bin/python bench/outputs.py
"""

from __future__ import annotations

import os
import threading
import time

import httpx
from service_process import computed_study, running_service

SPEC = {"params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1}, "scan": {"name": "omega", "values": [4.4]},
        "grid": {"x": {"coord": "x_s", "start": 0.5, "num": 1}, "y": {"coord": "v_s", "start": 0.0, "num": 1}},
        "integration": {"method": "fixed", "n_transient": 2, "n_record": 2, "steps_per_period": 100000},
        "store": {"chunk_scan": 1, "chunk_x": 1, "chunk_y": 1}}


def _tree_rss(sid: int) -> int:
    """Resident bytes of every process in session `sid` (the service and what it started)."""
    total = 0
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            if os.getsid(int(pid)) != sid:
                continue
            with open(f"/proc/{pid}/statm") as f:
                total += int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, IndexError):
            continue
    return total


def main() -> int:
    with running_service("pgt-outputs-", ready_seconds=240) as (proc, url):
        with httpx.Client(base_url=url, timeout=600) as http:
            sid = computed_study(http, SPEC)
            http.get(f"/studies/{sid}/trajectory", params={"scan": 4.4, "x": 0.5, "y": 0, "periods": 1})  # warm
            for periods in (64, 256):
                base = _tree_rss(proc.pid)
                peak = [base]
                status: list[float] = []
                stop = threading.Event()

                def watch() -> None:
                    with httpx.Client(base_url=url, timeout=60) as h:
                        for _ in range(20_000):
                            if stop.is_set():
                                return
                            peak[0] = max(peak[0], _tree_rss(proc.pid))
                            t = time.perf_counter()
                            h.get(f"/studies/{sid}")
                            status.append(time.perf_counter() - t)
                            time.sleep(0.1)

                watcher = threading.Thread(target=watch)
                watcher.start()
                t0 = time.perf_counter()
                r = http.get(f"/studies/{sid}/trajectory", params={"scan": 4.4, "x": 0.5, "y": 0, "periods": periods})
                took = time.perf_counter() - t0
                stop.set()
                watcher.join(timeout=60)
                body = r.json() if r.status_code == 200 else {}
                print(f"periods {periods:3d} ({periods * 100000:.2g} steps): HTTP {r.status_code}, {len(r.content) / 1e6:.2f} MB"
                      f" of JSON, {len(body.get('t', []))} samples (stride {body.get('stride')}, "
                      f"{body.get('points_integrated')} integrated), {took:.1f} s; status max "
                      f"{1e3 * max(status, default=float('nan')):.0f} ms over {len(status)}; peak RSS of the service's "
                      f"processes +{(peak[0] - base) / 2**20:.0f} MiB over {base / 2**20:.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
