"""Dask worker plugins of the runner (imported only when Dask runs the cells)."""

from __future__ import annotations

import signal
import threading
from typing import Any

from distributed import WorkerPlugin


class IgnoreInterrupt(WorkerPlugin):
    """For the LocalCluster's own workers: they share the runner's process group, so a Ctrl-C in the
    terminal reaches them too, and a worker dying of it would turn the cells it ran into failures.
    The runner stops the cells itself (its stop event), so these workers ignore SIGINT."""

    def setup(self, worker: Any) -> None:
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
