"""A deployment safe by default (issue 30, items 1 and 5): the shipped compose file and image
have no default secret, publish on loopback and run as a user; the service refuses to listen
off loopback without a real token; the cluster speaks TLS, the local one and a scheduler and
workers as separate processes; and no process the service started outlives its SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import psutil
import pytest
import yaml

from api.client import Client
from service.settings import Settings, is_loopback

from helpers import SMALL_SPEC
from procs import BIN, ROOT, Service, free_port, kill, spawn, wait_for

STRONG = "Zt3r9-kLq2Vx8WmPa4Ne"


def test_compose_and_image_have_no_default_secret_publish_on_loopback_and_run_as_a_user():
    text = (ROOT / "docker-compose.yml").read_text()
    compose = yaml.safe_load(text)
    services = compose["services"]
    assert "change-me" not in text and "change-me" not in (ROOT / "Dockerfile").read_text()
    api, postgres = services["api"]["environment"], services["postgres"]["environment"]
    # compose's ${VAR:?message}: `docker compose up` stops with the message when VAR is unset
    assert api["PGT_API_TOKEN"].startswith("${PGT_API_TOKEN:?")
    assert postgres["POSTGRES_PASSWORD"].startswith("${PGT_DB_PASSWORD:?")
    assert "${PGT_DB_PASSWORD" in api["PGT_DATABASE_URL"] and ":pgt@" not in api["PGT_DATABASE_URL"]
    for name, svc in services.items():
        for port in svc.get("ports", []):
            assert port.startswith(("127.0.0.1:", "${PGT_PUBLISH:-127.0.0.1}:")), (name, port)
    for name in ("scheduler", "worker"):
        command = services[name]["command"]
        for flag in ("--tls-ca-file", "--tls-cert", "--tls-key"):
            assert flag in command, (name, flag)
        assert "certs:/certs:ro" in services[name]["volumes"]
    assert {"PGT_TLS_CA_FILE", "PGT_TLS_CERT", "PGT_TLS_KEY"} <= set(api)
    assert services["certs"]["command"][:3] == ["python", "-m", "service.tls"]
    assert services["scheduler"]["depends_on"]["certs"]["condition"] == "service_completed_successfully"
    joined = (ROOT / "Dockerfile").read_text().replace("\\\n", " ")  # continued lines as one
    lines = [line.strip() for line in joined.splitlines() if line.strip() and not line.lstrip().startswith("#")]
    users = [line.split()[1] for line in lines if line.startswith("USER ")]
    assert users and users[-1] not in ("root", "0")
    assert lines.index(f"USER {users[-1]}") < next(i for i, line in enumerate(lines) if line.startswith("CMD"))
    copies = [i for i, line in enumerate(lines) if line.startswith("COPY")]
    deps = next(i for i, line in enumerate(lines) if line.startswith("RUN") and "pip install" in line)
    assert lines[copies[0]].split()[1:-1] == ["pyproject.toml"] and copies[0] < deps < copies[1]
    assert all(i > deps for i in copies if any(p in lines[i] for p in ("pgtcore", "worker", "service", "api")))


def test_exposure_rules():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost") and is_loopback("127.3.0.1")
    assert not is_loopback("0.0.0.0") and not is_loopback("::") and not is_loopback("10.0.0.1")
    assert Settings(api_token=None).exposure_problems("127.0.0.1") == []
    for token in (None, "change-me", "CHANGE-ME", "short", "a" * 40):
        assert Settings(api_token=token).exposure_problems("0.0.0.0"), token
    assert Settings(api_token=STRONG).exposure_problems("0.0.0.0") == []
    plain = Settings(api_token=STRONG, scheduler="tcp://scheduler:8786")
    assert "not TLS" in plain.exposure_problems("0.0.0.0")[0]
    assert Settings(scheduler="tcp://127.0.0.1:8786").exposure_problems("127.0.0.1") == []
    assert Settings(scheduler="tls://scheduler:8786").exposure_problems("127.0.0.1") == []
    assert Settings(scheduler="tcp://scheduler:8786", insecure_scheduler=True).exposure_problems("127.0.0.1") == []


@pytest.mark.parametrize("token", [None, "change-me", "password", "short-token", "ab\ncd-0123456789abcdef"],
                         ids=["none", "change-me", "password", "short", "newline"])
def test_the_service_refuses_to_start_off_loopback_without_a_real_token(tmp_path, token):
    """The real process, as the image's CMD starts it (--host 0.0.0.0): exit 2 with the reason
    on stderr, the token never echoed, and nothing listening."""
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("PGT_")}
    env.update({"PGT_DATA_ROOT": str(tmp_path)})
    if token is not None:
        env["PGT_API_TOKEN"] = token
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "service", "--host", "0.0.0.0", "--port", str(port)], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    assert "Traceback" not in done.stderr and done.stderr.startswith("pgt-study: "), done.stderr
    assert "PGT_API_TOKEN" in done.stderr
    if token:
        assert token not in done.stderr
    assert time.monotonic() - t0 < 20  # before the app's stack is imported (seconds on a loaded machine)
    with pytest.raises(httpx.ConnectError):
        httpx.get(f"http://127.0.0.1:{port}/health", timeout=2)


def test_the_local_cluster_speaks_tls_only():
    """Another local user who finds the LocalCluster's loopback port cannot use it."""
    from distributed import Client as DaskClient
    from distributed.security import Security

    from worker.run.campaign import connect

    with connect(None, 1) as client:
        address = client.scheduler.address
        assert address.startswith("tls://127.0.0.1:")
        assert client.submit(sum, [1, 2]).result(timeout=30) == 3
        with pytest.raises((OSError, TimeoutError)):
            DaskClient(address.replace("tls://", "tcp://"), timeout=3, set_as_default=False)
        with pytest.raises((OSError, TimeoutError)):  # TLS with a certificate of its own
            DaskClient(address, timeout=3, security=Security.temporary(), set_as_default=False)


def _tls_args(folder: Path) -> list[str]:
    return ["--tls-ca-file", str(folder / "cluster.pem"), "--tls-cert", str(folder / "cluster.pem"),
            "--tls-key", str(folder / "cluster.key")]


@pytest.mark.slow
def test_a_tls_scheduler_workers_and_the_service_as_processes(tmp_path):
    """docker-compose.yml's topology as local processes: certificates from `python -m
    service.tls`, a TLS scheduler and two TLS workers, the service with PGT_TLS_*; a study
    runs to the end, and a client without the certificate cannot connect to the scheduler."""
    from distributed import Client as DaskClient
    from distributed.security import Security

    certs, other = tmp_path / "certs", tmp_path / "other"
    for folder in (certs, other):
        subprocess.run([sys.executable, "-m", "service.tls", str(folder)], cwd=ROOT, check=True, timeout=60,
                       capture_output=True)
    assert (certs / "cluster.key").stat().st_mode & 0o077 == 0  # the key readable by its owner only
    port = free_port()
    address = f"tls://127.0.0.1:{port}"
    procs = [spawn([str(BIN / "dask"), "scheduler", "--protocol", "tls", "--host", "127.0.0.1", "--port", str(port),
                    "--dashboard-address", "127.0.0.1:0", "--no-show", *_tls_args(certs)], log=tmp_path / "sched.log")]
    svc = None
    try:
        wait_for(lambda: __import__("socket").create_connection(("127.0.0.1", port), timeout=1).close() or True, 60,
                 "scheduler port")
        procs += [spawn([str(BIN / "dask"), "worker", address, "--nworkers", "1", "--nthreads", "1", "--host",
                         "127.0.0.1", "--no-dashboard", *_tls_args(certs)], log=tmp_path / f"worker{i}.log")
                  for i in range(2)]
        with pytest.raises((OSError, TimeoutError)):  # plaintext
            DaskClient(address.replace("tls://", "tcp://"), timeout=3, set_as_default=False)
        wrong = Security(tls_ca_file=str(other / "cluster.pem"), tls_client_cert=str(other / "cluster.pem"),
                         tls_client_key=str(other / "cluster.key"), require_encryption=True)
        with pytest.raises((OSError, TimeoutError)):  # another certificate
            DaskClient(address, timeout=3, security=wrong, set_as_default=False)
        svc = Service(tmp_path / "svc", {"PGT_SCHEDULER": address, "PGT_TLS_CA_FILE": str(certs / "cluster.pem"),
                                         "PGT_TLS_CERT": str(certs / "cluster.pem"),
                                         "PGT_TLS_KEY": str(certs / "cluster.key"), "PGT_API_TOKEN": STRONG}).start()
        client = Client(svc.url, token=STRONG)
        sid = client.submit(SMALL_SPEC)
        assert client.wait(sid, timeout=300, progress=False)["state"] == "done"
        assert client.status(sid)["progress"]["cells_done"] == 72
    finally:
        if svc is not None:
            svc.stop()
        for p in reversed(procs):
            kill(p)


@pytest.mark.slow
def test_a_sigkilled_service_leaves_no_process_behind(tmp_path):
    """SIGKILL to the service's main PID alone (the OOM killer, a supervisor that kills only
    it): its render processes, multiprocessing's resource tracker, the kernel warm-up and the
    cluster's workers all end, checked by PID (a render process and the tracker outlived it
    in 2 of 2 trials before)."""
    svc = Service(tmp_path).start(ready=False)
    try:
        main = psutil.Process(svc.proc.pid)

        def started() -> list[psutil.Process] | None:
            # one render process and two cluster workers (all spawned: spawn_main), the tracker
            children = main.children(recursive=True)
            lines = [" ".join(p.cmdline()) for p in children]
            spawned = sum("spawn_main" in line for line in lines)
            tracker = any("resource_tracker" in line for line in lines)
            return children if spawned >= 3 and tracker else None

        children = wait_for(started, 90, "render processes, cluster workers and the resource tracker")
        described = {p.pid: " ".join(p.cmdline())[-80:] for p in children}
        os.kill(main.pid, signal.SIGKILL)
        svc.proc.wait(timeout=30)
        _, alive = psutil.wait_procs(children, timeout=30)
        assert not alive, [described[p.pid] for p in alive]
    finally:
        svc.stop()


def _listening_on(root: psutil.Process, port: int) -> psutil.Process | None:
    """The process of `root`'s tree that listens on 127.0.0.1:`port`, its children first (the
    service also holds the status port's socket, for the next listener, and never accepts)."""
    for p in [*root.children(recursive=True), root]:
        try:
            if any(c.status == psutil.CONN_LISTEN and c.laddr.port == port for c in p.net_connections("tcp")):
                return p
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
    return None


@pytest.mark.slow
def test_the_status_listener_is_a_process_of_its_own_that_ends_with_a_sigkilled_service(tmp_path):
    """PGT_STATUS_PORT is served by a child process (its own GIL: status never waits for the
    service's event loop), with the service's token rules; a SIGKILL to the service's main
    PID alone ends it too (worker/run/lifeline.py), checked by its PID."""
    status_port = free_port()
    svc = Service(tmp_path, {"PGT_STATUS_PORT": str(status_port), "PGT_API_TOKEN": STRONG}).start(ready=False)
    try:
        main = psutil.Process(svc.proc.pid)
        listener = wait_for(lambda: _listening_on(main, status_port), 60, "a process listening on the status port")
        assert listener.pid != main.pid and listener.ppid() == main.pid
        assert _listening_on(main, svc.port).pid == main.pid  # the service's own port stays with it
        status_url = f"http://127.0.0.1:{status_port}"
        # a spawned interpreter importing the routes: ~10 s on a quiet machine, 30-40 s at load 5-12
        wait_for(lambda: httpx.get(f"{status_url}/health", timeout=5).status_code == 200, 120, "the listener's answer")
        assert httpx.get(f"{status_url}/studies", timeout=30).status_code == 401  # the same token rules
        assert httpx.get(f"{status_url}/studies", timeout=30,
                         headers={"Authorization": f"Bearer {STRONG}"}).json()["total"] == 0
        os.kill(main.pid, signal.SIGKILL)
        svc.proc.wait(timeout=30)
        gone, alive = psutil.wait_procs([listener], timeout=10)
        assert not alive, f"the status listener (pid {listener.pid}) outlived the service"
    finally:
        svc.stop()


@pytest.mark.slow
def test_a_status_listener_that_dies_is_started_again_on_the_same_port(tmp_path):
    """A SIGKILLed listener (an OOM kill, an operator's mistake) is replaced by a new child on
    the same port while the service runs, which answers as before; the socket stays the
    service's meanwhile, so a request sent in the gap waits instead of being refused."""
    status_port = free_port()
    svc = Service(tmp_path, {"PGT_STATUS_PORT": str(status_port), "PGT_API_TOKEN": STRONG}).start(ready=False)
    auth = {"Authorization": f"Bearer {STRONG}"}
    status_url = f"http://127.0.0.1:{status_port}"
    try:
        main = psutil.Process(svc.proc.pid)
        first = wait_for(lambda: _listening_on(main, status_port), 60, "a process listening on the status port")
        assert first.pid != main.pid
        wait_for(lambda: httpx.get(f"{status_url}/health", timeout=5).status_code == 200, 120, "the listener's answer")
        assert httpx.get(f"{status_url}/studies", timeout=30, headers=auth).status_code == 200
        os.kill(first.pid, signal.SIGKILL)
        # sent at once: answered by the next listener from the backlog, not refused (one request,
        # waiting as long as a spawn takes on a busy machine)
        assert httpx.get(f"{status_url}/studies", timeout=120, headers=auth).json()["total"] == 0
        second = wait_for(lambda: _listening_on(main, status_port), 60, "a new listener")
        assert second.pid not in (first.pid, main.pid) and second.ppid() == main.pid
        assert httpx.get(f"{status_url}/health", timeout=30).status_code == 200
        os.kill(main.pid, signal.SIGKILL)
        svc.proc.wait(timeout=30)
        _, alive = psutil.wait_procs([second], timeout=10)
        assert not alive, f"the restarted listener (pid {second.pid}) outlived the service"
    finally:
        svc.stop()


@pytest.mark.slow
def test_a_sigterm_to_the_service_group_ends_it_and_its_listener_for_good(tmp_path):
    """`docker stop`, systemd and `timeout` signal the whole process group: the listener gets
    the SIGTERM as the service does. It is not started again then (a first version of the
    restart did, and the service never exited); the service ends, and no child is left."""
    status_port = free_port()
    svc = Service(tmp_path, {"PGT_STATUS_PORT": str(status_port), "PGT_API_TOKEN": STRONG}).start(ready=False)
    try:
        main = psutil.Process(svc.proc.pid)
        wait_for(lambda: httpx.get(f"http://127.0.0.1:{status_port}/health", timeout=5).status_code == 200, 120,
                 "the listener's answer")
        children = main.children(recursive=True)
        svc.signal(signal.SIGTERM)
        svc.proc.wait(timeout=90)
        _, alive = psutil.wait_procs(children, timeout=30)
        assert not alive, f"left behind: {[p.pid for p in alive]}"
        assert "starting it again" not in svc.log.read_text()
    finally:
        svc.stop()
