"""The Dask executor: a LocalCluster of 2 workers on loopback runs a small matrix with the same
isolation and answers as the local pool; a TLS-secured scheduler is reached with Dask's security
settings."""

from __future__ import annotations

import subprocess

import pytest

from tests.bench.cli_argv import run_argv
from tests.bench.tls_certificates import make_certificates
from uavbench.matrix.config import parse_config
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


def test_local_cluster_on_loopback_runs_the_matrix_like_the_local_pool(tmp_path, dask_executor):
    cfg = parse_config(SMALL, "small.toml", tmp_path)
    executor = dask_executor(jobs=2)
    assert executor.cluster is not None
    assert executor.cluster.scheduler_address.startswith("tls://127.0.0.1:")
    workers = executor.client.scheduler_info()["workers"]
    assert len(workers) == 2 and all(addr.startswith("tls://127.0.0.1:") for addr in workers)
    on_dask = run_matrix(
        cfg, tmp_path / "dask.sqlite", RunOptions(progress=False, revision="dask-test", executor=executor)
    )
    executor.close()  # its workers leave the cores to the local pool (closed again at teardown: a no-op)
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


def test_tls_scheduler_with_dask_security_settings(tmp_path, loopback_cluster):
    pytest.importorskip("cryptography")
    from distributed.security import Security

    paths = make_certificates(tmp_path, ("node",))
    ca, cert, key = paths["ca"], paths["node"], paths["node-key"]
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
    cluster = loopback_cluster("tls", security)
    address = cluster.scheduler_address
    assert address.startswith("tls://127.0.0.1:")
    db = tmp_path / "tls.sqlite"
    proc = subprocess.run(
        run_argv(
            config,
            db,
            "--scheduler",
            address,
            "--tls-ca-file",
            str(ca),
            "--tls-cert",
            str(cert),
            "--tls-key",
            str(key),
            "-q",
        ),
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0, proc.stderr
    assert "5 cells stored this run" in proc.stdout and f"dask scheduler {address}" in proc.stdout
    # TLS files with a plain tcp:// address are refused in one line
    bad = subprocess.run(
        run_argv(
            config,
            db,
            "--scheduler",
            "tcp://127.0.0.1:1",
            "--tls-ca-file",
            str(ca),
        ),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "tls://" in bad.stderr and bad.stderr.strip().count("\n") == 0
