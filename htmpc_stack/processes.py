"""The supervisor's processes: their bookkeeping, their start in a process group that dies with the supervisor,
their stop by escalating signals, and the probes run before a start (a taken router port, a stack already there).
"""

from __future__ import annotations

import ctypes
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from htmpc_stack.keys import ANY_STACK_ALIVE
from htmpc_stack.profile import ProcessSpec
from htmpc_stack.zconfig import SessionConfig, open_session, parse_endpoint

log = logging.getLogger("htmpc_stack.supervisor")

PREFLIGHT_TIMEOUT_S = 120.0
"""Longest the profile check may take (it imports every node's modules once) [s]."""

PR_SET_PDEATHSIG = 1
"""Linux ``prctl`` option: the signal a process gets when the thread that started it exits."""


@dataclass
class ManagedProcess:
    """A running process of the stack and its bookkeeping."""

    spec: ProcessSpec
    log_path: Path
    popen: subprocess.Popen | None = None
    restarts: int = 0
    alive: bool = False
    stopping: bool = False
    events: list[str] = field(default_factory=list)
    log_offset: int = 0
    """Size of the log when this process was last spawned [bytes]: its own output starts there."""
    relayed_offset: int = 0
    """How far the log has been scanned for progress lines [bytes]."""

    @property
    def pid(self) -> int | None:
        return self.popen.pid if self.popen else None

    @property
    def started(self) -> bool:
        """A process was spawned for it (it may have exited since)."""
        return self.popen is not None

    def exited(self) -> int | None:
        """Exit code, or None while it runs (and if it was never started: see :attr:`started`)."""
        return None if self.popen is None else self.popen.poll()

    @property
    def running(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    def new_log_lines(self) -> list[str]:
        """The complete lines its log gained since the last call (a partial last line waits for its end)."""
        try:
            with open(self.log_path, "rb") as f:
                f.seek(self.relayed_offset)
                chunk = f.read()
        except OSError:
            return []
        complete = chunk[:chunk.rfind(b"\n") + 1]
        self.relayed_offset += len(complete)
        return complete.decode(errors="replace").splitlines()


def tail(path: Path, lines: int = 15, offset: int = 0) -> str:
    """The last lines of a log file from byte ``offset`` on (one spawn's own output), for error messages."""
    try:
        with open(path, "rb") as f:
            f.seek(offset)
            text = f.read().decode(errors="replace")
    except OSError:
        return "(no log)"
    kept = [line for line in text.splitlines() if not line.startswith("--- supervisor:")]
    return "\n".join(kept[-lines:]) if kept else "(nothing written)"


def child_setup(parent_pid: int) -> Callable[[], None] | None:
    """What a child runs between fork and exec: die with the supervisor (Linux parent-death signal).

    SIGTERM, so a node still shuts down cleanly (the controller and the drivers command zero); a
    process still in its constructor has no handler yet and ends at once. The parent-death signal is
    sent when the *thread* that spawned the child ends: spawn from a thread that lives as long as the
    supervisor (the CLI spawns from the main thread). None where prctl is unavailable.
    """
    if not sys.platform.startswith("linux"):
        return None
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl  # resolved before fork: no loading in the child
    except (OSError, AttributeError):
        return None
    sigterm = int(signal.SIGTERM)

    def setup() -> None:
        prctl(PR_SET_PDEATHSIG, sigterm, 0, 0, 0)
        if os.getppid() != parent_pid:  # the supervisor died before prctl took effect
            os.kill(os.getpid(), sigterm)

    return setup


def port_in_use(endpoint: str) -> OSError | None:
    """None if a listener could bind ``endpoint`` (``tcp/`` or ``tls/<host>:<port>``) now, else the bind error."""
    parts = parse_endpoint(endpoint)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as Zenoh's listener: TIME_WAIT is no obstacle
        try:
            probe.bind((parts.host, parts.port))
        except OSError as exc:
            return exc
    return None


def accepts_connections(host: str, port: int) -> bool:
    """Whether a TCP listener accepts a connection on ``host:port`` now (1 s at most)."""
    try:
        socket.create_connection((host, port), timeout=1.0).close()
    except OSError:
        return False
    return True


def stack_on(config: SessionConfig, wait_s: float = 2.0) -> list[str]:
    """The liveliness tokens that answer on the Zenoh router ``config`` connects to (any robot, any run)."""
    try:
        session = open_session(config)
    except zenoh.ZError:  # a client finds no router there (or the router refuses its credentials)
        return []
    try:
        deadline = time.monotonic() + wait_s
        while True:
            replies = session.liveliness().get(ANY_STACK_ALIVE, timeout=min(1.0, wait_s))
            keys = sorted({str(r.ok.key_expr) for r in replies if r.ok is not None})
            if keys or time.monotonic() >= deadline:
                return keys
            time.sleep(0.2)  # the connection to the router may still be under way
    finally:
        session.close()


def signal_group(proc: ManagedProcess, sig: signal.Signals) -> None:
    """Send ``sig`` to the process's group (pgid = its PID): only processes the supervisor started."""
    if proc.popen is None:
        return
    try:
        os.killpg(proc.popen.pid, sig)
    except ProcessLookupError:
        pass


def stop_processes(procs: list[ManagedProcess], timeout_s: float) -> None:
    """SIGINT, then SIGTERM, then SIGKILL, each waited for ``timeout_s``, until none of ``procs`` runs."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        for proc in procs:
            if proc.running:
                proc.stopping = True
                signal_group(proc, sig)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and any(p.running for p in procs):
            time.sleep(0.05)
        if not any(p.running for p in procs):
            return
        if sig is not signal.SIGKILL:
            log.warning("%s still running after %s; escalating",
                        ", ".join(p.spec.name for p in procs if p.running), sig.name)


def kill_leftovers(processes: Iterable[ManagedProcess]) -> None:
    """Kill whatever is left in each started process's group (e.g. a compiler the controller had started)."""
    for proc in processes:
        if proc.popen is not None:
            proc.popen.poll()
            try:
                os.killpg(proc.popen.pid, signal.SIGKILL)  # its group: only what it started
            except (ProcessLookupError, PermissionError):
                pass


def preflight_problems(profile_path: Path, host: str | None, timeout_s: float) -> str | None:
    """Run the profile check (:mod:`htmpc_stack.preflight`) in a process of its own: None if it passes, else the
    problems it found (``subprocess.TimeoutExpired`` after ``timeout_s``)."""
    command = [sys.executable, "-m", "htmpc_stack.preflight", "--profile", str(profile_path)]
    if host is not None:
        command += ["--host", host]
    result = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s, stdin=subprocess.DEVNULL)
    if result.returncode == 0:
        return None
    return (result.stderr or result.stdout).strip() or f"exit status {result.returncode}"


def write_json(path: Path, doc: object) -> None:
    """Write ``doc`` as JSON to ``path`` in one step (a reader sees the old file or the new one, never half)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2))
    tmp.replace(path)
