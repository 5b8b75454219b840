"""Fixtures of the bench tests: the Dask clusters on loopback that the Dask tests run on, set up in
one place and always shut down after the test."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import ExitStack
from typing import Any

import pytest


@pytest.fixture
def dask_executor() -> Iterator[Callable[..., Any]]:
    """Makes uavbench's own local Dask executor (``DaskExecutor``: a TLS LocalCluster on 127.0.0.1
    with throw-away credentials); each one made is closed after the test."""
    from uavbench.matrix.executors import DaskExecutor

    made: list[DaskExecutor] = []

    def make(jobs: int = 1, **options: Any) -> DaskExecutor:
        executor = DaskExecutor(jobs=jobs, **options)
        made.append(executor)
        return executor

    yield make
    for executor in made:
        executor.close()


@pytest.fixture
def loopback_cluster() -> Iterator[Callable[..., Any]]:
    """Starts a cluster the way a user starts one for ``uavbench run --scheduler``: a
    ``distributed.LocalCluster`` of one single-threaded worker process on 127.0.0.1, no dashboard,
    no memory limit, over ``protocol`` (with ``security`` for tls); shut down after the test."""
    from distributed import LocalCluster

    with ExitStack() as stack:

        def start(protocol: str = "tcp", security: Any = None) -> LocalCluster:
            secured = {} if security is None else {"security": security}
            cluster = LocalCluster(
                n_workers=1,
                threads_per_worker=1,
                processes=True,
                protocol=protocol,
                host="127.0.0.1",
                dashboard_address=None,
                memory_limit=0,
                **secured,
            )
            return stack.enter_context(cluster)

        yield start
