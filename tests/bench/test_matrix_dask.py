"""The Dask executor: a LocalCluster of 2 workers on loopback runs a small matrix with the same
isolation and answers as the local pool; a TLS-secured scheduler is reached with Dask's security
settings."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from uavbench.matrix.config import parse_config
from uavbench.matrix.executors import DaskExecutor
from uavbench.matrix.runner import RunOptions, run_matrix

pytest.importorskip("distributed")

SMALL = """
name = "dask-small"
time_limit_s = 20
grace_s = 5
lambdas = [0.5]
routes = ["dp", "flow-strong/highs", "tsp-mtz/highs", "dp-tsp", "star"]

[[instances]]
name = "tiny"
sensors = 4
seeds = [1, 2]
"""


def test_local_cluster_on_loopback_runs_the_matrix_like_the_local_pool(tmp_path):
    cfg = parse_config(SMALL, "small.toml", tmp_path)
    executor = DaskExecutor(jobs=2)
    try:
        assert executor.cluster is not None
        assert executor.cluster.scheduler_address.startswith("tls://127.0.0.1:")
        workers = executor.client.scheduler_info()["workers"]
        assert len(workers) == 2 and all(addr.startswith("tls://127.0.0.1:") for addr in workers)
        on_dask = run_matrix(
            cfg, tmp_path / "dask.sqlite", RunOptions(progress=False, revision="dask-test", executor=executor)
        )
    finally:
        executor.close()
    local = run_matrix(cfg, tmp_path / "local.sqlite", RunOptions(jobs=2, progress=False, revision="dask-test"))
    assert on_dask.stored == local.stored == 10 and not on_dask.interrupted
    theirs = {r["cell_key"]: r for r in local.rows}
    for r in on_dask.rows:
        assert r["executor"].startswith("dask LocalCluster")
        other = theirs[r["cell_key"]]
        assert r["status"] == other["status"]
        assert r["objective"] == pytest.approx(other["objective"], rel=1e-9)
        assert r["peak_rss_mb"] > 0 and r["overhead_s"] is not None
    assert {r["status"] for r in on_dask.rows} <= {"optimal", "feasible"}


def _openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=60)


def _certificates(folder: Path) -> tuple[Path, Path, Path]:
    """A throw-away CA and one certificate for 127.0.0.1 signed by it."""
    _openssl(
        "req",
        "-x509",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-keyout",
        "ca.key",
        "-out",
        "ca.pem",
        "-days",
        "1",
        "-subj",
        "/CN=uavbench test CA",
        cwd=folder,
    )
    _openssl(
        "req",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-keyout",
        "node.key",
        "-out",
        "node.csr",
        "-subj",
        "/CN=127.0.0.1",
        cwd=folder,
    )
    (folder / "ext.cnf").write_text("subjectAltName = IP:127.0.0.1, DNS:localhost\n")
    _openssl(
        "x509",
        "-req",
        "-in",
        "node.csr",
        "-CA",
        "ca.pem",
        "-CAkey",
        "ca.key",
        "-CAcreateserial",
        "-out",
        "node.pem",
        "-days",
        "1",
        "-extfile",
        "ext.cnf",
        cwd=folder,
    )
    return folder / "ca.pem", folder / "node.pem", folder / "node.key"


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl command to make certificates")
def test_tls_scheduler_with_dask_security_settings(tmp_path):
    from distributed import LocalCluster
    from distributed.security import Security

    ca, cert, key = _certificates(tmp_path)
    security = Security(
        require_encryption=True,
        tls_ca_file=str(ca),
        tls_scheduler_cert=str(cert),
        tls_scheduler_key=str(key),
        tls_worker_cert=str(cert),
        tls_worker_key=str(key),
        tls_client_cert=str(cert),
        tls_client_key=str(key),
    )
    config = tmp_path / "small.toml"
    config.write_text(SMALL.replace("seeds = [1, 2]", "seeds = [3]"))
    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=True,
        protocol="tls",
        host="127.0.0.1",
        security=security,
        dashboard_address=None,
        memory_limit=0,
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tls://127.0.0.1:")
        db = tmp_path / "tls.sqlite"
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "uavbench",
                "run",
                str(config),
                "--db",
                str(db),
                "--scheduler",
                address,
                "--tls-ca-file",
                str(ca),
                "--tls-cert",
                str(cert),
                "--tls-key",
                str(key),
                "-q",
            ],
            capture_output=True,
            text=True,
            timeout=180,
        )
    assert proc.returncode == 0, proc.stderr
    assert "5 cells stored this run" in proc.stdout and f"dask scheduler {address}" in proc.stdout
    # TLS files with a plain tcp:// address are refused in one line
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "uavbench",
            "run",
            str(config),
            "--db",
            str(db),
            "--scheduler",
            "tcp://127.0.0.1:1",
            "--tls-ca-file",
            str(ca),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "tls://" in bad.stderr and bad.stderr.strip().count("\n") == 0
