"""Where tasks run: a local pool of N runner threads, or a Dask cluster. Either way each task is one
:func:`~uavbench.matrix.isolation.run_isolated` call (one worker process with its own limits), and
every answer comes back to the runner's main thread, the one writer of the store.

Both executors hand finished tasks over through a queue: ``submit(tag, task, limits)`` and then
``done(timeout)`` for what has finished since.
"""

from __future__ import annotations

import os
import queue
import uuid
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

from uavbench.errors import UserError
from uavbench.matrix.isolation import LiveProcesses, fork_available, run_isolated
from uavbench.matrix.tasks import Limits, Task, TaskOutcome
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

    def submit(self, tag: Any, task: Task, limits: Limits, priority: int = 0) -> None:
        raise NotImplementedError

    def _collect(self, tag: Any, future: Any) -> tuple[Any, TaskOutcome]:
        raise NotImplementedError

    def done(self, timeout: float) -> list[tuple[Any, TaskOutcome]]:
        """Finished tasks as (tag, outcome); waits up to ``timeout`` for the first."""
        out: list[tuple[Any, TaskOutcome]] = []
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


def _failed(tag: Any, exc: BaseException, host: str = "") -> tuple[Any, TaskOutcome]:
    return tag, TaskOutcome.harness_failure(exc, host)


class LocalExecutor(Executor):
    def __init__(self, jobs: int) -> None:
        super().__init__()
        self.jobs = jobs
        self.live = LiveProcesses()
        self.pool = ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="uavbench-cell")
        self.description = f"local, {jobs} job{'s' if jobs != 1 else ''}"
        if fork_available():
            Zygote.get()  # start the fork server now, while the probe is being prepared

    def submit(self, tag: Any, task: Task, limits: Limits, priority: int = 0) -> None:
        future = self.pool.submit(self._run, task, limits)
        self._pending[tag] = future

        def finished(f: Future[TaskOutcome], t: Any = tag) -> None:
            self._done.put((t, f))

        future.add_done_callback(finished)

    def _run(self, task: Task, limits: Limits) -> TaskOutcome:
        if self.live.stopping.is_set():
            return TaskOutcome.interrupted()
        return run_isolated(task, limits, self.live)

    def _collect(self, tag: Any, future: Future[TaskOutcome]) -> tuple[Any, TaskOutcome]:
        if future.cancelled():
            return tag, TaskOutcome.interrupted()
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


def _dask_task(task: Task, limits: dict[str, Any], stop_event: str) -> TaskOutcome:
    """Runs inside a Dask worker: the same isolation as locally, plus a cluster-wide stop flag."""
    from distributed import Event

    event = Event(stop_event)

    def stopped() -> bool:
        try:
            return bool(event.is_set())
        except Exception:  # a scheduler that cannot be asked is no reason to stop
            return False

    if stopped():
        return TaskOutcome.interrupted()
    return run_isolated(task, Limits(**limits), stop_check=stopped)


#: what no HTTP server of a cluster uavbench starts may serve (Dask would serve worker pages, metrics
#: and JSON on the scheduler's port 8787 even with its dashboard off)
_NO_HTTP: dict[str, list[str]] = {"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}
DASHBOARD_ADDRESS = "127.0.0.1:8787"


def _tls_file(option: str, path: str) -> str:
    if not os.path.isfile(path):
        raise UserError(f"{option} {path!r}: no such file")
    if not os.access(path, os.R_OK):
        raise UserError(f"{option} {path!r}: not readable")
    return path


def security_from(
    address: str | None, ca_file: str | None, cert: str | None, key: str | None, insecure: bool = False
) -> Any:
    """Dask TLS settings for the scheduler at ``address``: the given files, else Dask's own
    configuration (``distributed.comm.tls.ca-file``, ``.client.cert``, ``.client.key``).

    Only ``tls://`` (encrypted, and both ends show a certificate of one CA) is accepted; a plain
    ``tcp://`` scheduler, where anyone who reaches the port can run code and results travel as
    pickles, only with ``insecure`` (the caller warns). Anything else is a one-line UserError."""
    import dask
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.security import Security

    if not address:
        raise UserError("--scheduler needs an address: tls://HOST:PORT")
    scheme = address.split("://", 1)[0].lower() if "://" in address else ""
    if scheme not in ("tls", "tcp"):
        shown = f"'{scheme}://'" if scheme else "no scheme"
        raise UserError(
            f"scheduler address {address!r} has {shown}: use tls://HOST:PORT "
            "(or tcp://HOST:PORT with --insecure on a network you trust)"
        )
    try:
        _, location = parse_address(address)
        host, port = parse_host_port(location)
    except (ValueError, TypeError):
        host, port = "", None
    if not host or not isinstance(port, int) or not 0 < port < 65536:
        raise UserError(f"scheduler address {address!r} is not {scheme}://HOST:PORT")
    given = {k: v for k, v in (("tls_ca_file", ca_file), ("tls_client_cert", cert), ("tls_client_key", key)) if v}
    if scheme == "tcp":
        if given:
            raise UserError("TLS files were given, but the scheduler address is tcp://: write tls://HOST:PORT")
        if not insecure:
            raise UserError(
                f"refusing the unencrypted, unauthenticated scheduler {address}: anyone who reaches it "
                "can run code here; use tls:// with --tls-ca-file/--tls-cert/--tls-key, or pass "
                "--insecure on a network you trust"
            )
        return Security()
    if insecure:
        raise UserError("--insecure is only for a tcp:// scheduler; a tls:// one needs no exception")
    ca = ca_file or dask.config.get("distributed.comm.tls.ca-file", None)
    client_cert = cert or dask.config.get("distributed.comm.tls.client.cert", None)
    client_key = key or dask.config.get("distributed.comm.tls.client.key", None)
    if not ca:
        raise UserError(
            f"the tls:// scheduler {address} needs --tls-ca-file PEM (the CA that signed the "
            "cluster's certificates), or distributed.comm.tls.ca-file in Dask's config"
        )
    if not client_cert:
        raise UserError(
            f"the tls:// scheduler {address} needs --tls-cert PEM (this client's certificate, "
            "signed by the same CA; add --tls-key unless the file holds the key)"
        )
    files = {"tls_ca_file": _tls_file("--tls-ca-file", ca), "tls_client_cert": _tls_file("--tls-cert", client_cert)}
    if client_key:
        files["tls_client_key"] = _tls_file("--tls-key", client_key)
    try:
        security = Security(require_encryption=True, **files)
        security.get_connection_args("client")  # reads the files: a bad PEM fails here, in one line
    except (OSError, ValueError) as exc:  # ssl.SSLError is an OSError
        raise UserError(f"cannot use the TLS files for {address}: {exc}") from None
    return security


class DaskExecutor(Executor):
    """Tasks on a Dask cluster: the one at ``address`` (reached with ``security``; see
    :func:`security_from`) or, without one, a LocalCluster of ``jobs`` single-threaded workers on
    loopback, speaking TLS with throw-away credentials (``Security.temporary()``, in memory only), so
    that no other local user can submit work to it. No HTTP server serves anything unless
    ``dashboard`` asks for Dask's dashboard (on 127.0.0.1)."""

    def __init__(
        self,
        jobs: int,
        address: str | None = None,
        security: Any = None,
        connect_timeout_s: float = 30.0,
        dashboard: bool = False,
    ) -> None:
        super().__init__()
        self.jobs = jobs
        try:
            import dask
            from distributed import Client, Event, LocalCluster
            from distributed.security import Security
        except ImportError as exc:
            raise UserError(f"the Dask executor needs dask[distributed]: {exc}") from None
        self.cluster = None
        self.dashboard_link: str | None = None
        self._config = None if (dashboard and address is None) else dask.config.set(_NO_HTTP)
        try:
            if address is None:
                try:
                    credentials = Security.temporary()
                except ImportError as exc:
                    raise UserError(f"the local Dask cluster needs the 'cryptography' package for TLS: {exc}") from None
                self.cluster = LocalCluster(
                    n_workers=jobs,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    protocol="tls",
                    security=credentials,
                    dashboard_address=DASHBOARD_ADDRESS if dashboard else None,
                    worker_dashboard_address=None,
                    memory_limit=0,
                    silence_logs=50,
                    scheduler_kwargs=None if dashboard else {"dashboard_address": "127.0.0.1:0"},
                )
                self.client = Client(self.cluster, timeout=connect_timeout_s)
                if dashboard:
                    self.dashboard_link = self.cluster.dashboard_link
                self.description = (
                    f"dask LocalCluster, {jobs} worker{'s' if jobs != 1 else ''} on 127.0.0.1 "
                    "(TLS, temporary credentials)"
                )
            else:
                kwargs = {"security": security} if security is not None else {}
                self.client = Client(address, timeout=connect_timeout_s, **kwargs)
                workers = len(self.client.scheduler_info().get("workers", {}))
                self.description = f"dask scheduler {address}, {workers} worker{'s' if workers != 1 else ''}"
        except UserError:
            self.close()
            raise
        except Exception as exc:  # refused, timed out, a TLS handshake that failed, ...
            self.close()
            why = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise UserError(f"cannot reach the Dask scheduler {address or '(local)'}: {why}") from None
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

    def submit(self, tag: Any, task: Task, limits: Limits, priority: int = 0) -> None:
        future = self.client.submit(
            _dask_task,
            task,
            limits.to_dict(),
            self.stop_name,
            pure=False,
            priority=priority,
            key=f"uavbench-{task.kind}-{uuid.uuid4().hex}",
        )
        self._pending[tag] = future
        future.add_done_callback(lambda f, t=tag: self._done.put((t, f)))

    def _collect(self, tag: Any, future: Any) -> tuple[Any, TaskOutcome]:
        if future.cancelled():
            return tag, TaskOutcome.interrupted()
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
        if self._config is not None:
            self._config.__exit__(None, None, None)
            self._config = None
