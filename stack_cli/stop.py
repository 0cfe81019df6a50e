"""The one stop request of the commands: SIGINT or SIGTERM sets it, the command's loops poll it."""

from __future__ import annotations

import signal
import threading
import time
from types import FrameType
from typing import Any

POLL_S = 0.05
"""How often :meth:`StopFlag.wait` looks at the flag [s]."""


class StopFlag(threading.Event):
    """Set by SIGINT/SIGTERM (or :meth:`set`). The handler only assigns an attribute: it takes no lock, so it
    cannot deadlock with the main thread it interrupts (``threading.Event.set`` takes one). An Event, so the
    benches that take one (``stop.is_set()``, ``stop.wait(s)``) take it."""

    def __init__(self) -> None:
        super().__init__()
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def install(self) -> StopFlag:
        """Handle SIGINT and SIGTERM from now on (on the main thread only: signals reach it alone, and a test
        may run a command on another thread)."""
        if threading.current_thread() is not threading.main_thread():
            return self
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, self._handler)
        return self

    def __enter__(self) -> StopFlag:
        """:meth:`install`, keeping the handlers it replaces for :meth:`__exit__` to put back."""
        if threading.current_thread() is threading.main_thread():
            self._previous = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
        return self.install()

    def __exit__(self, *_exc: object) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
        self._previous = {}

    def _handler(self, signum: int, _frame: FrameType | None) -> None:
        self.signum = signum

    def is_set(self) -> bool:
        return self.signum is not None or super().is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """Whether the flag is set within ``timeout`` [s] (None: wait until it is), polled every :data:`POLL_S`."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self.is_set():
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                return False
            time.sleep(POLL_S if left is None else min(POLL_S, left))
        return True
