"""Where tasks run: a local pool of N runner threads, or a Dask cluster. Either way each task is one
:func:`~uavbench.matrix.isolation.run_isolated` call (one worker process with its own limits), and
every answer comes back to the runner's main thread, the one writer of the store.

Both executors hand finished tasks over through a queue: ``submit(tag, task, limits)`` and then
``done(timeout)`` for what has finished since.
"""

from __future__ import annotations

import queue
import uuid
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

from uavbench.errors import UserError
from uavbench.matrix.isolation import Limits, LiveProcesses, fork_available, run_isolated
from uavbench.matrix.zygote import Zygote


class Executor:
    description = "executor"

    def __init__(self) -> None:
        self._done: queue.Queue[tuple[Any, Any]] = queue.Queue()
        self._pending: dict[Any, Any] = {}

    @property
    def pending(self) -> int:
        return len(self._pending)

    @property
    def capacity(self) -> int:
        """Tasks it runs at once (the runner leases about twice as many cells)."""
        return int(getattr(self, "jobs", 1))

    def submit(self, tag: Any, task: dict[str, Any], limits: Limits, priority: int = 0) -> None:
        raise NotImplementedError

    def _collect(self, tag: Any, future: Any) -> tuple[Any, dict[str, Any]]:
        raise NotImplementedError

    def done(self, timeout: float) -> list[tuple[Any, dict[str, Any]]]:
        """Finished tasks as (tag, outcome); waits up to ``timeout`` for the first."""
        out: list[tuple[Any, dict[str, Any]]] = []
        try:
            item = self._done.get(timeout=timeout)
        except queue.Empty:
            return out
        while True:
            tag, future = item
            self._pending.pop(tag, None)
            out.append(self._collect(tag, future))
            try:
                item = self._done.get_nowait()
            except queue.Empty:
                return out

    def stop(self) -> None:
        """End every running task now and drop the queued ones."""

    def close(self) -> None:
        """Release the executor's resources."""


def _failed(tag: Any, exc: BaseException, host: str = "") -> tuple[Any, dict[str, Any]]:
    return tag, {
        "outcome": "crashed", "payload": None, "exit_code": None, "signal": None, "wall_time_s": 0.0,
        "peak_rss_mb": 0.0, "log_tail": f"{type(exc).__name__}: {exc}", "host": host, "worker_pid": None,
        "harness": True,
    }


class LocalExecutor(Executor):
    def __init__(self, jobs: int) -> None:
        super().__init__()
        self.jobs = jobs
        self.live = LiveProcesses()
        self.pool = ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="uavbench-cell")
        self.description = f"local, {jobs} job{'s' if jobs != 1 else ''}"
        if fork_available():
            Zygote.get()  # start the fork server now, while the probe is being prepared

    def submit(self, tag: Any, task: dict[str, Any], limits: Limits, priority: int = 0) -> None:
        future = self.pool.submit(self._run, task, limits)
        self._pending[tag] = future

        def finished(f: Future[dict[str, Any]], t: Any = tag) -> None:
            self._done.put((t, f))

        future.add_done_callback(finished)

    def _run(self, task: dict[str, Any], limits: Limits) -> dict[str, Any]:
        if self.live.stopping.is_set():
            return {"outcome": "interrupted", "payload": None}
        return run_isolated(task, limits, self.live)

    def _collect(self, tag: Any, future: Future[dict[str, Any]]) -> tuple[Any, dict[str, Any]]:
        if future.cancelled():
            return tag, {"outcome": "interrupted", "payload": None}
        try:
            return tag, future.result()
        except BaseException as exc:  # a failure of the harness itself, not of the task
            return _failed(tag, exc)

    def stop(self) -> None:
        self.live.kill_all()
        self.pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


# --------------------------------------------------------------------------- Dask


def _dask_task(task: dict[str, Any], limits: dict[str, Any], stop_event: str) -> dict[str, Any]:
    """Runs inside a Dask worker: the same isolation as locally, plus a cluster-wide stop flag."""
    from distributed import Event

    event = Event(stop_event)

    def stopped() -> bool:
        try:
            return bool(event.is_set())
        except Exception:  # a scheduler that cannot be asked is no reason to stop
            return False

    if stopped():
        return {"outcome": "interrupted", "payload": None}
    return run_isolated(task, Limits(**limits), stop_check=stopped)


def security_from(
    address: str | None, ca_file: str | None, cert: str | None, key: str | None, require_encryption: bool = False
) -> Any:
    """Dask TLS settings: the given files, or Dask's own configuration (distributed.comm.tls.*)."""
    from distributed.security import Security

    given = {k: v for k, v in (("tls_ca_file", ca_file), ("tls_client_cert", cert), ("tls_client_key", key)) if v}
    if given and not (address or "").startswith("tls://"):
        raise UserError("TLS files were given, but the scheduler address does not start with tls://")
    if (address or "").startswith("tls://") and given and not ca_file:
        raise UserError("a tls:// scheduler needs --tls-ca-file (and usually --tls-cert/--tls-key)")
    if given:
        return Security(require_encryption=True, **given)
    return Security(require_encryption=True) if require_encryption else Security()


class DaskExecutor(Executor):
    """Tasks on a Dask cluster: the one at ``address`` or, without one, a LocalCluster of ``jobs``
    single-threaded workers listening on loopback only (no dashboard)."""

    def __init__(self, jobs: int, address: str | None = None, security: Any = None,
                 connect_timeout_s: float = 30.0) -> None:
        super().__init__()
        self.jobs = jobs
        try:
            from distributed import Client, Event, LocalCluster
        except ImportError as exc:
            raise UserError(f"the Dask executor needs dask[distributed]: {exc}") from None
        self.cluster = None
        try:
            if address is None:
                self.cluster = LocalCluster(
                    n_workers=jobs, threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address=None, worker_dashboard_address=None, memory_limit=0,
                    silence_logs=50,
                )
                self.client = Client(self.cluster, timeout=connect_timeout_s)
                self.description = f"dask LocalCluster, {jobs} worker{'s' if jobs != 1 else ''} on 127.0.0.1"
            else:
                kwargs = {"security": security} if security is not None else {}
                self.client = Client(address, timeout=connect_timeout_s, **kwargs)
                workers = len(self.client.scheduler_info().get("workers", {}))
                self.description = f"dask scheduler {address}, {workers} worker{'s' if workers != 1 else ''}"
        except (OSError, TimeoutError) as exc:
            self.close()
            raise UserError(f"cannot reach the Dask scheduler {address or '(local)'}: {exc}") from None
        self.stop_name = f"uavbench-stop-{uuid.uuid4().hex}"
        self.stop_event = Event(self.stop_name, client=self.client)
        if self.cluster is not None:  # our own workers: the runner alone answers Ctrl-C, and stops them
            from uavbench.matrix.dask_plugins import IgnoreInterrupt

            self.client.register_plugin(IgnoreInterrupt(), name="uavbench-ignore-sigint")

    @property
    def capacity(self) -> int:
        try:
            workers = self.client.scheduler_info().get("workers", {})
            return max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))
        except Exception:  # a scheduler that cannot be asked: a guess is enough here
            return max(1, self.jobs)

    def submit(self, tag: Any, task: dict[str, Any], limits: Limits, priority: int = 0) -> None:
        future = self.client.submit(
            _dask_task, task, limits.to_dict(), self.stop_name, pure=False, priority=priority,
            key=f"uavbench-{task.get('kind', 'task')}-{uuid.uuid4().hex}",
        )
        self._pending[tag] = future
        future.add_done_callback(lambda f, t=tag: self._done.put((t, f)))

    def _collect(self, tag: Any, future: Any) -> tuple[Any, dict[str, Any]]:
        if future.cancelled():
            return tag, {"outcome": "interrupted", "payload": None}
        try:
            return tag, future.result()
        except BaseException as exc:  # a worker lost for good (KilledWorker), ...
            return _failed(tag, exc, host="dask")

    def stop(self) -> None:
        try:
            self.stop_event.set()
            self.client.cancel(list(self._pending.values()))
        except Exception:  # stopping must never raise
            pass

    def close(self) -> None:
        for closer in (getattr(self, "client", None), self.cluster):
            if closer is not None:
                try:
                    closer.close()
                except Exception:  # closing a broken cluster must not mask the real error
                    pass
