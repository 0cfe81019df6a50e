"""The life cycle every emulator shares: start, close, ``with``, its threads, its paced tick, its ``main``.

An emulator subclasses :class:`EmulatorService` and implements :meth:`EmulatorService._open` (bind its servers,
register how to close each with :meth:`EmulatorService._on_close`, start its own threads with
:meth:`EmulatorService._spawn`). ``start()`` opens it (a failure to bind closes what was opened and re-raises the
``OSError``); ``start(clock=True)`` on an emulator with a ``tick_s`` also runs :meth:`EmulatorService.step` every
``tick_s`` on a thread, at a steady rate (far behind, as on a loaded machine, it skips rather than bursts);
``close()`` stops and joins every thread, then closes what was opened, newest first (idempotent).

:func:`emulator_main` is the body of every ``python -m emulators.X``: its arguments parsed, logging to stderr,
then the emulator served until Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from types import TracebackType
from typing import Protocol, Self, TypeVar

JOIN_TIMEOUT_S = 5.0
"""How long :meth:`EmulatorService.close` waits for each thread [s]."""
FAR_BEHIND_TICKS = 10
"""A tick loop this many periods late restarts its schedule from now (no burst of catch-up ticks)."""

E = TypeVar("E", bound=AbstractContextManager[object])


class _Serving(Protocol):
    @property
    def port(self) -> int: ...


class EmulatorService:
    """Start, close and the tick thread of an emulator (see the module docstring)."""

    error_type: type[Exception] = RuntimeError
    """The emulator's own error: a second start, a port asked of a server that is not serving."""
    tick_s: float | None = None
    """The control period [s] :meth:`step` is run at with ``start(clock=True)``; None: no tick thread."""
    thread_name = "emulator"
    """Prefix of the threads' names."""

    def __init__(self) -> None:
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._closers: list[Callable[[], None]] = []
        self._running = False

    # -- for subclasses ----------------------------------------------------------------------------------------

    def _open(self) -> None:
        """Bind the servers and start the emulator's own threads (an ``OSError`` when a port is taken)."""

    def _started(self) -> None:
        """Called once open (and ticking): say so in the log."""

    def _port_of(self, server: _Serving | None, missing: str) -> int:
        """The port ``server`` serves on; the emulator's error saying ``missing`` when there is none."""
        if server is None:
            raise self.error_type(missing)
        return server.port

    def _wake(self) -> None:
        """Wake the emulator's own threads so they see the stop (a selector's wake socket)."""

    def _on_close(self, closer: Callable[[], None]) -> None:
        """Run ``closer`` on :meth:`close`, after the threads have stopped (newest first)."""
        self._closers.append(closer)

    def _spawn(self, target: Callable[[], None], name: str) -> threading.Thread:
        """Start a daemon thread the emulator owns; :meth:`close` joins it."""
        thread = threading.Thread(target=target, name=f"{self.thread_name}-{name}", daemon=True)
        self._threads.append(thread)
        thread.start()
        return thread

    def step(self, ticks: int = 1) -> object:
        """Advance ``ticks`` control periods (emulators with a ``tick_s``)."""
        raise NotImplementedError

    # -- life cycle --------------------------------------------------------------------------------------------

    @property
    def running(self) -> bool:
        """Between :meth:`start` and :meth:`close`."""
        return self._running

    @property
    def stopping(self) -> bool:
        """:meth:`close` has been called: the emulator's threads end."""
        return self._stop.is_set()

    def start(self, *, clock: bool = True) -> Self:
        """Open the emulator; with ``clock`` (and a ``tick_s``) run :meth:`step` on a thread every ``tick_s``."""
        if self._running:
            raise self.error_type("emulator already started")
        self._running = True
        self._stop.clear()
        try:
            self._open()
        except OSError:
            self.close()
            raise
        if clock and self.tick_s is not None:
            self._spawn(self._tick_loop, "tick")
        self._started()
        return self

    def close(self) -> None:
        """Stop and join every thread, then close everything opened, newest first (idempotent)."""
        self._stop.set()
        self._wake()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(JOIN_TIMEOUT_S)
        self._threads = []
        closers, self._closers = self._closers, []
        for closer in reversed(closers):
            closer()
        self._running = False

    def __enter__(self) -> Self:
        return self if self._running else self.start()

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()

    def _tick_loop(self) -> None:
        period_s = self.tick_s
        assert period_s is not None  # started only with a tick_s
        next_due = time.monotonic()
        while not self._stop.is_set():
            self.step()
            next_due += period_s
            now = time.monotonic()
            if next_due < now - FAR_BEHIND_TICKS * period_s:  # far behind (a loaded machine): skip, do not burst
                next_due = now
            self._stop.wait(max(0.0, next_due - now))


def emulator_main(parser: argparse.ArgumentParser, argv: list[str] | None, build: Callable[[argparse.Namespace], E],
                  ready: Callable[[argparse.Namespace, E, threading.Event], None] | None = None) -> None:
    """The body of every ``python -m emulators.X``: parse ``argv``, log to stderr, ``build(args)`` the emulator,
    serve it (``with``) until Ctrl-C or SIGTERM; ``ready(args, emulator, stop)`` runs once it is open (it may
    start a thread that sets ``stop``)."""
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    emulator = build(args)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with emulator:
        if ready is not None:
            ready(args, emulator, stop)
        try:
            stop.wait()
        except KeyboardInterrupt:
            pass
