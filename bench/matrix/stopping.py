"""How the runner meets SIGINT and SIGTERM: both become KeyboardInterrupt in the main thread while a
matrix runs, and neither may land in the middle of writing a cell.

A stop ends the running cells (their process groups are killed) and stores only what finished
before it; a cell the stop ended is never stored (see :mod:`uavbench.matrix.isolation`), so the next
run computes it.
"""

from __future__ import annotations

import signal
import threading
from typing import Any


class DeferInterrupt:
    """Hold Ctrl-C (and SIGTERM) back while a cell is being written, then deliver it: a stop never
    costs the cell that was just finishing."""

    def __enter__(self) -> DeferInterrupt:
        self.pending = False
        self.saved: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.saved[sig] = signal.signal(sig, self._hold)
        return self

    def __init__(self, deliver: bool = True) -> None:
        self.deliver = deliver  # False: a stop is already under way, a further signal changes nothing

    def _hold(self, signum: int, frame: Any) -> None:
        self.pending = True

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self.saved.items():
            signal.signal(sig, handler)
        if self.pending and self.deliver and exc[0] is None:
            raise KeyboardInterrupt


class SigTerm:
    """Turn SIGTERM into KeyboardInterrupt in the main thread while the runner runs."""

    def __enter__(self) -> SigTerm:
        self.old = None
        if threading.current_thread() is threading.main_thread():

            def handler(signum: int, frame: Any) -> None:
                raise KeyboardInterrupt

            self.old = signal.signal(signal.SIGTERM, handler)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.old is not None:
            signal.signal(signal.SIGTERM, self.old)
