"""The service as the benches run it: `python -m service` on a free 127.0.0.1 port with its own
data directory and one LocalCluster worker, in a session of its own (so that its render
processes and cluster can be measured and stopped together), and the waits every bench does
(ready, a study done). Shared by bench/load.py and bench/outputs.py."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import httpx

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def running_service(prefix: str, env: dict[str, str] | None = None,
                    ready_seconds: float = 180) -> Iterator[tuple[subprocess.Popen, str]]:
    """(process, base URL) of a service that answers /ready; SIGTERM (then SIGKILL) to its
    whole session on the way out."""
    data = Path(tempfile.mkdtemp(prefix=prefix))
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    proc = subprocess.Popen([sys.executable, "-m", "service", "--port", str(port)], cwd=ROOT,
                            env={**os.environ, "PGT_DATA_ROOT": str(data), "PGT_WORKERS": "1", **(env or {})},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        with httpx.Client(base_url=url, timeout=10) as http:
            deadline = time.monotonic() + ready_seconds
            while True:
                try:
                    if http.get("/ready", timeout=3).status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError(f"the service did not get ready in {ready_seconds:.0f} s")
                time.sleep(0.3)
        yield proc, url
    finally:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=40)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()


def computed_study(http: httpx.Client, spec: dict, seconds: float = 240) -> str:
    """Submit `spec`, wait until the study is done (AssertionError past `seconds`); its id."""
    sid = http.post("/studies", json={"spec": spec}).json()["id"]
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and http.get(f"/studies/{sid}").json()["state"] != "done":
        time.sleep(0.3)
    assert http.get(f"/studies/{sid}").json()["state"] == "done", "study did not finish"
    return sid
