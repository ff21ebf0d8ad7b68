"""docker-compose.yml is valid and runs commands that exist; the same topology runs here
as real local processes: PostgreSQL (server binaries), a Dask scheduler, two workers and
the API, end to end."""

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
import numpy as np
import pytest
import yaml

from api.client import Client

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def test_compose_file_is_valid_and_its_commands_exist():
    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    services = compose["services"]
    assert {"scheduler", "worker", "api", "postgres"} <= set(services)
    for name in ("scheduler", "worker", "api"):
        svc = services[name]
        assert svc.get("image") == "pgt-study"
        command = svc["command"]
        assert (BIN / command[0]).exists() or shutil.which(command[0]), command
        if command[:2] == ["python", "-m"]:
            subprocess.run([sys.executable, "-c", f"import {command[2]}.__main__"], check=True, cwd=ROOT)
        else:
            subprocess.run([str(BIN / command[0]), *command[1:2], "--help"], check=True, capture_output=True)
    assert services["worker"]["command"][2] == "tls://scheduler:8786"  # TLS: tests/ops/test_deployment.py
    assert services["api"]["environment"]["PGT_SCHEDULER"] == "tls://scheduler:8786"
    assert "postgresql+psycopg://" in services["api"]["environment"]["PGT_DATABASE_URL"]
    for volume in ("studies", "pgdata"):
        assert volume in compose["volumes"]
    dockerfile = (ROOT / "Dockerfile").read_text()
    for line in dockerfile.splitlines():
        if line.startswith("COPY"):
            for src in line.split()[1:-1]:
                assert (ROOT / src).exists(), src


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _postgres_binaries() -> Path | None:
    for candidate in [shutil.which("initdb"), *sorted(Path("/usr/lib/postgresql").glob("*/bin/initdb"))]:
        if candidate:
            return Path(candidate).resolve().parent
    return None


@pytest.fixture
def postgres():
    bindir = _postgres_binaries()
    if bindir is None:
        pytest.skip("PostgreSQL server binaries are not installed")
    user = "postgres"
    try:
        pwd.getpwnam(user)
    except KeyError:
        subprocess.run(["useradd", "--system", "--no-create-home", user], check=True)
    base = Path(tempfile.mkdtemp(prefix="pgt-pg-"))
    os.chmod(base, 0o777)
    data = base / "data"
    port = _free_port()
    as_user = ["runuser", "-u", user, "--"] if os.geteuid() == 0 else []
    subprocess.run([*as_user, str(bindir / "initdb"), "-D", str(data), "-U", "pgt", "--auth=trust"], check=True,
                   capture_output=True)
    subprocess.run([*as_user, str(bindir / "pg_ctl"), "-D", str(data), "-o", f"-p {port} -k {base} -h 127.0.0.1",
                    "-l", str(base / "log"), "-w", "start"], check=True, capture_output=True)
    yield f"postgresql+psycopg://pgt@127.0.0.1:{port}/postgres"
    subprocess.run([*as_user, str(bindir / "pg_ctl"), "-D", str(data), "-m", "immediate", "stop"], capture_output=True)
    shutil.rmtree(base, ignore_errors=True)


def _spawn(args: list[str], env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen(args, cwd=ROOT, env={**os.environ, **(env or {})}, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


@pytest.mark.slow
def test_scheduler_workers_api_and_postgres_as_processes(postgres, tmp_path):
    sched_port, api_port = _free_port(), _free_port()
    scheduler = f"tcp://127.0.0.1:{sched_port}"
    procs = [_spawn([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(sched_port),
                     "--dashboard-address", ":0"])]
    try:
        time.sleep(2)
        procs += [_spawn([str(BIN / "dask"), "worker", scheduler, "--nworkers", "1", "--nthreads", "1"])
                  for _ in range(2)]
        procs.append(_spawn([sys.executable, "-m", "service", "--port", str(api_port)],
                            {"PGT_DATA_ROOT": str(tmp_path), "PGT_DATABASE_URL": postgres, "PGT_SCHEDULER": scheduler,
                             "PGT_API_TOKEN": "secret"}))
        url = f"http://127.0.0.1:{api_port}"
        deadline = time.time() + 120
        while time.time() < deadline:
            try:
                if httpx.get(f"{url}/ready", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.3)
        assert httpx.get(f"{url}/studies").status_code == 401  # token on, as in compose
        client = Client(url, token="secret")
        spec = {"scan": {"name": "eps", "values": [0.005, 0.02]}, "grid": {"x": {"coord": "x_s", "num": 4},
                "y": {"coord": "v_s", "num": 4}}, "integration": {"n_transient": 80, "n_record": 8},
                "store": {"chunk_scan": 1, "chunk_x": 2, "chunk_y": 4}}
        sid = client.submit(spec)
        assert client.wait(sid, timeout=240, progress=False)["state"] == "done"
        ds = client.open(sid)
        assert ds.sizes["eps"] == 2 and np.isfinite(ds.dsr.values).all()  # named after the scanned parameter
        assert client.basin(sid, 0.005).shape == (4, 4)
    finally:
        for p in reversed(procs):
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait()
