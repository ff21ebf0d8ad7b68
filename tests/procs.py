"""Real processes for the operational drills: the service under uvicorn, a Dask scheduler
and workers, PostgreSQL from its server binaries. Everything listens on 127.0.0.1."""

from __future__ import annotations

import os
import pwd
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def spawn(args: list[str], env: dict | None = None, log: Path | None = None) -> subprocess.Popen:
    out = open(log, "ab") if log else subprocess.DEVNULL
    return subprocess.Popen(args, cwd=ROOT, env={**os.environ, **(env or {})}, stdout=out, stderr=out,
                            start_new_session=True)


def kill(proc: subprocess.Popen, sig: int = signal.SIGKILL) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass
    proc.wait()


def wait_for(predicate, timeout: float, what: str, interval: float = 0.2):
    """Poll `predicate` until it returns something truthy; bounded in time."""
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        try:
            last = predicate()
            if last:
                return last
        except (httpx.HTTPError, OSError):
            pass
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout} s waiting for {what} (last: {last!r})")


class Service:
    def __init__(self, data: Path, env: dict | None = None, port: int | None = None) -> None:
        self.data = data
        self.port = port or free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.env = {"PGT_DATA_ROOT": str(data), "PGT_WORKERS": "2", **(env or {})}
        self.proc: subprocess.Popen | None = None
        self.log = data / f"service-{self.port}.log"

    def start(self, ready: bool = True, timeout: float = 120) -> "Service":
        self.data.mkdir(parents=True, exist_ok=True)
        self.proc = spawn([sys.executable, "-m", "service", "--port", str(self.port)], self.env, self.log)
        wait_for(lambda: httpx.get(f"{self.url}/health", timeout=2).status_code == 200, timeout, "service up")
        if ready:
            wait_for(lambda: httpx.get(f"{self.url}/ready", timeout=5).status_code == 200, timeout, "service ready")
        return self

    def signal(self, sig: int) -> None:
        os.killpg(self.proc.pid, sig)

    def kill(self) -> None:
        kill(self.proc)

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=40)
            except subprocess.TimeoutExpired:
                self.kill()
        if self.proc:  # the cluster's processes too, whatever the service left
            kill(self.proc)


class Postgres:
    """A PostgreSQL server from its binaries, stoppable and restartable on the same port."""

    def __init__(self) -> None:
        candidates = [shutil.which("initdb"), *map(str, sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb")))]
        found = next((c for c in candidates if c), None)
        self.bindir = Path(found).resolve().parent if found else None
        self.base = Path(tempfile.mkdtemp(prefix="pgt-pg-"))
        self.port = free_port()
        self.url = f"postgresql+psycopg://pgt@127.0.0.1:{self.port}/postgres"

    @property
    def available(self) -> bool:
        return self.bindir is not None

    def _as_user(self) -> list[str]:
        if os.geteuid() != 0:
            return []
        try:
            pwd.getpwnam("postgres")
        except KeyError:
            subprocess.run(["useradd", "--system", "--no-create-home", "postgres"], check=True)
        return ["runuser", "-u", "postgres", "--"]

    def init(self) -> "Postgres":
        os.chmod(self.base, 0o777)
        subprocess.run([*self._as_user(), str(self.bindir / "initdb"), "-D", str(self.base / "data"), "-U", "pgt",
                        "--auth=trust"], check=True, capture_output=True)
        return self.start()

    def start(self) -> "Postgres":
        subprocess.run([*self._as_user(), str(self.bindir / "pg_ctl"), "-D", str(self.base / "data"), "-o",
                        f"-p {self.port} -k {self.base} -h 127.0.0.1", "-l", str(self.base / "log"), "-w", "start"],
                       check=True, capture_output=True)
        return self

    def stop(self, mode: str = "fast") -> None:
        subprocess.run([*self._as_user(), str(self.bindir / "pg_ctl"), "-D", str(self.base / "data"), "-m", mode,
                        "stop"], capture_output=True)

    def destroy(self) -> None:
        self.stop("immediate")
        shutil.rmtree(self.base, ignore_errors=True)


class Scheduler:
    def __init__(self, port: int | None = None) -> None:
        self.port = port or free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None

    def start(self) -> "Scheduler":
        self.proc = spawn([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                           "--dashboard-address", "127.0.0.1:0", "--no-show"])
        wait_for(lambda: socket.create_connection(("127.0.0.1", self.port), timeout=1).close() or True, 60,
                 "scheduler port")
        return self

    def worker(self) -> subprocess.Popen:
        return spawn([str(BIN / "dask"), "worker", self.address, "--nworkers", "1", "--nthreads", "1",
                      "--host", "127.0.0.1", "--no-dashboard"])
