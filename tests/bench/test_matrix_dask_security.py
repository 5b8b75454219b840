"""Who may use uavbench's Dask clusters: the local cluster speaks TLS with throw-away credentials and
serves no HTTP pages (unless asked), so another local user can neither submit work nor read worker
pages; a remote scheduler must be tls:// (plain tcp:// only with --insecure, which warns), and a bad
address is one line and exit 2."""

from __future__ import annotations

import subprocess
import sys
import urllib.error
import urllib.request

import pytest

from uavbench.errors import UserError
from uavbench.matrix.executors import security_from

pytest.importorskip("distributed")

CONFIG = """
name = "dask-security"
time_limit_s = 20
grace_s = 5
lambdas = [0.5]
routes = ["dp"]

[[instances]]
name = "tiny"
sensors = 3
seeds = [1]
"""
PAGES = ("/", "/status", "/info/main/workers.html", "/health", "/metrics", "/json/identity.json")


def _http_status(port: int, path: str) -> int | None:
    """The HTTP status of a GET, or None when nothing listens."""
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=5) as reply:
            return int(reply.status)
    except urllib.error.HTTPError as exc:
        return int(exc.code)
    except (urllib.error.URLError, ConnectionError, TimeoutError):
        return None


def _stranger_can_connect(address: str, **kwargs: object) -> bool:
    from distributed import Client

    try:
        client = Client(address, timeout=5, **kwargs)
    except Exception:  # refused: what we want
        return False
    client.close()
    return True


def test_local_cluster_refuses_clients_without_its_credentials_and_serves_no_pages(dask_executor):
    from distributed.security import Security

    executor = dask_executor(jobs=1)
    address = executor.cluster.scheduler_address
    assert address.startswith("tls://127.0.0.1:") and "TLS" in executor.description
    assert executor.client.submit(sum, [1, 2]).result(timeout=30) == 3  # the runner's own client works
    plain = "tcp://" + address.split("://", 1)[1]
    assert not _stranger_can_connect(address)  # no credentials at all
    assert not _stranger_can_connect(plain)
    assert not _stranger_can_connect(address, security=Security.temporary())  # credentials of its own
    assert not _stranger_can_connect(plain, security=Security.temporary())
    # the scheduler's and the worker's HTTP servers (Dask always binds one) answer nothing
    ports = [executor.cluster.scheduler.http_server.port]
    ports += list(executor.client.run(lambda dask_worker: dask_worker.http_server.port).values())
    assert 8787 not in ports
    for port in ports:
        for path in PAGES:
            assert _http_status(port, path) in (None, 404), (port, path)


def test_dashboard_only_when_asked_and_on_loopback(dask_executor):
    executor = dask_executor(jobs=1, dashboard=True)
    port = executor.cluster.scheduler.http_server.port
    assert executor.dashboard_link and "127.0.0.1" in executor.dashboard_link
    assert _http_status(port, "/health") == 200


def _run(tmp_path, *args: str) -> subprocess.CompletedProcess[str]:
    (tmp_path / "c.toml").write_text(CONFIG)
    return subprocess.run(
        [sys.executable, "-m", "uavbench", "run", "c.toml", "--db", "s.db", "-q", *args],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=tmp_path,
    )


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--scheduler", "foo://127.0.0.1:8786"], "'foo://'"),
        (["--scheduler", "127.0.0.1:8786"], "no scheme"),
        (["--scheduler", "tls://127.0.0.1:notaport"], "is not tls://HOST:PORT"),
        (["--scheduler", "tcp://127.0.0.1:8786"], "--insecure"),
        (["--scheduler", "tls://127.0.0.1:8786"], "needs --tls-ca-file"),
        (["--scheduler", "tls://127.0.0.1:8786", "--tls-ca-file", "c.toml"], "needs --tls-cert"),
        (
            ["--scheduler", "tls://127.0.0.1:8786", "--tls-ca-file", "missing.pem", "--tls-cert", "c.toml"],
            "no such file",
        ),
        (
            ["--scheduler", "tls://127.0.0.1:8786", "--tls-ca-file", "c.toml", "--tls-cert", "c.toml"],
            "cannot use the TLS files",
        ),
        (["--scheduler", "tls://127.0.0.1:8786", "--insecure"], "only for a tcp://"),
        (["--dask", "--insecure"], "need --scheduler"),
        (["--dask-dashboard"], "needs --dask"),
    ],
)
def test_bad_scheduler_options_are_one_line_and_exit_2(tmp_path, args, fragment):
    proc = _run(tmp_path, *args)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and fragment in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "s.db").exists()


def test_plain_tcp_scheduler_runs_only_with_insecure_and_a_warning(tmp_path, loopback_cluster):
    address = loopback_cluster("tcp").scheduler_address
    assert address.startswith("tcp://")
    proc = _run(tmp_path, "--scheduler", address, "--insecure")
    assert proc.returncode == 0, proc.stderr
    assert "warning: --insecure" in proc.stderr and "1 cells stored this run" in proc.stdout


def test_security_from_reads_dask_config_for_tls_files(tmp_path):
    import dask

    with dask.config.set(
        {
            "distributed.comm.tls.ca-file": str(tmp_path / "absent.pem"),
            "distributed.comm.tls.client.cert": str(tmp_path / "absent.pem"),
        }
    ):
        with pytest.raises(UserError, match="--tls-ca-file .*no such file"):
            security_from("tls://127.0.0.1:8786", None, None, None)
