"""Supervisor: starts the stack's processes group by group and stops them in reverse order.

Start-up: each group's processes are spawned, then the supervisor waits for every one of them to
declare its liveliness token (``@alive/<name>``) before starting the next group. A process that exits
or does not come alive in time fails the start-up with an error naming it and quoting its log.

Running: a process that exits unexpectedly is restarted with exponential backoff if its profile
allows it; a hardware process is never restarted: its loss is reported and the stack is stopped.
A frozen process loses its liveliness token after the lease; that is reported too.

Shutdown (Ctrl-C or :meth:`Supervisor.stop`): groups in reverse order, so the planner stops first and
the controller, on its way out, commands zero before the drivers stop; each process gets SIGINT,
then SIGTERM, then SIGKILL if it does not exit in time.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import zenoh

from htmpc_stack.keys import Keys
from htmpc_stack.profile import ProcessSpec, Profile
from htmpc_stack.zconfig import open_session, peer_config
from mm_description.errors import StackError

log = logging.getLogger(__name__)


class StartupError(StackError, RuntimeError):
    """A process failed to start; ``process`` names it."""

    def __init__(self, process: str, message: str) -> None:
        super().__init__(f"{process}: {message}")
        self.process = process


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

    @property
    def pid(self) -> int | None:
        return self.popen.pid if self.popen else None

    def exited(self) -> int | None:
        return None if self.popen is None else self.popen.poll()


def tail(path: Path, lines: int = 15) -> str:
    """The last lines of a log file, for error messages."""
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return "(no log)"


class Supervisor:
    """Runs the processes of a :class:`Profile`.

    Args:
        profile: the loaded profile.
        log_dir: one ``<name>.log`` per process is written here.
        startup_timeout_s: per group, time to wait for every liveliness token [s].
        stop_timeout_s: per escalation step at shutdown (SIGINT, then SIGTERM, then SIGKILL) [s].
    """

    def __init__(self, profile: Profile, log_dir: Path, startup_timeout_s: float = 120.0,
                 stop_timeout_s: float = 5.0) -> None:
        self.profile = profile
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.startup_timeout_s = startup_timeout_s
        self.stop_timeout_s = stop_timeout_s
        self.keys = Keys(profile.robot)
        self.processes: dict[str, ManagedProcess] = {
            name: ManagedProcess(profile.process(name), self.log_dir / f"{name}.log")
            for group in profile.groups for name in group
        }
        self.failure: str | None = None
        """Set when the stack lost a process it may not restart; the caller should stop."""
        self.reports: list[str] = []
        self._lock = threading.Lock()
        self._alive_changed = threading.Condition(self._lock)
        self._session: zenoh.Session | None = None
        self._liveliness_sub: zenoh.Subscriber | None = None
        self._logs: dict[str, IO[bytes]] = {}

    # ----------------------------------------------------------------------------------------------
    def _report(self, message: str, level: int = logging.WARNING) -> None:
        log.log(level, message)
        with self._lock:
            self.reports.append(message)

    def _spawn(self, proc: ManagedProcess) -> None:
        spec = proc.spec
        cmd = [sys.executable, "-m", spec.module, "--profile", str(self.profile.path), "--name", spec.name]
        logfile = open(proc.log_path, "ab")  # noqa: SIM115  (kept open for the child's lifetime)
        self._logs[spec.name] = logfile
        logfile.write(f"--- supervisor: starting {' '.join(cmd)}\n".encode())
        logfile.flush()
        proc.popen = subprocess.Popen(cmd, stdout=logfile, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                      start_new_session=True)  # Ctrl-C in the terminal reaches only us
        proc.stopping = False
        if spec.nice:
            try:
                os.setpriority(os.PRIO_PROCESS, proc.popen.pid, spec.nice)
            except OSError as exc:
                self._report(f"{spec.name}: cannot set niceness {spec.nice} ({exc}); it runs at the default priority")
        log.info("started %s (pid %d), log %s", spec.name, proc.popen.pid, proc.log_path)

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        name = self.keys.name_in(str(sample.key_expr), self.keys.all_alive)
        if name not in self.processes:
            return
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            proc = self.processes[name]
            was_alive, proc.alive = proc.alive, alive
            self._alive_changed.notify_all()
        if was_alive and not alive and not proc.stopping and proc.exited() is None:
            self._report(f"{name} lost its liveliness token but its process still runs (frozen?)")

    def _open_session(self) -> None:
        if self._session is None:
            self._session = open_session(peer_config(connect=(self.profile.router,), listen=(),
                                                     lease_ms=self.profile.lease_ms))
            self._liveliness_sub = self._session.liveliness().declare_subscriber(
                self.keys.all_alive, self._on_liveliness, history=True)

    @property
    def session(self) -> zenoh.Session:
        """The supervisor's own Zenoh session (a peer of the profile's router)."""
        self._open_session()
        assert self._session is not None
        return self._session

    # ----------------------------------------------------------------------------------------------
    def start(self) -> None:
        """Start every group in order, each gated on the liveliness of the previous one.

        Raises :class:`StartupError` naming the first process that failed; what had started is stopped.
        """
        try:
            for group in self.profile.groups:
                for name in group:
                    self._spawn(self.processes[name])
                self._open_session()
                self._wait_alive(group)
                log.info("group %s is up", ", ".join(group))
        except BaseException:
            self.stop()
            raise

    def _wait_alive(self, group: tuple[str, ...]) -> None:
        deadline = time.monotonic() + self.startup_timeout_s
        with self._lock:
            while True:
                for name in group:
                    code = self.processes[name].exited()
                    if code is not None:
                        raise StartupError(name, f"exited with code {code} during start-up; its log ends:\n"
                                                 f"{tail(self.processes[name].log_path)}")
                waiting = [n for n in group if not self.processes[n].alive]
                if not waiting:
                    return
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    name = waiting[0]
                    raise StartupError(name, f"not alive after {self.startup_timeout_s:.0f} s; its log ends:\n"
                                             f"{tail(self.processes[name].log_path)}")
                self._alive_changed.wait(min(remaining, 0.2))

    def poll(self) -> None:
        """Check every process once: restart a crashed one if allowed, else record the failure."""
        for name, proc in self.processes.items():
            code = proc.exited()
            if code is None or proc.stopping:
                continue
            policy = proc.spec.restart
            if proc.spec.hardware:
                self.failure = f"{name} (hardware) exited with code {code}; not restarted"
                self._report(self.failure, logging.ERROR)
                proc.stopping = True
            elif proc.restarts < policy.max_restarts:
                delay = policy.backoff_s * 2**proc.restarts
                proc.restarts += 1
                self._report(f"{name} exited with code {code}; restart {proc.restarts}/{policy.max_restarts} "
                             f"in {delay:.1f} s")
                time.sleep(delay)
                self._spawn(proc)
            else:
                self.failure = f"{name} exited with code {code} and may not be restarted again"
                self._report(self.failure, logging.ERROR)
                proc.stopping = True

    def run_until(self, predicate, timeout_s: float | None = None, period_s: float = 0.2) -> bool:
        """Poll the processes until ``predicate()`` is true (True), a failure, or the timeout (False)."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not predicate():
            self.poll()
            if self.failure is not None or (deadline is not None and time.monotonic() > deadline):
                return False
            time.sleep(period_s)
        return True

    def stop(self) -> None:
        """Stop the processes group by group in reverse order (SIGINT, SIGTERM, SIGKILL)."""
        for group in reversed(self.profile.groups):
            procs = [self.processes[n] for n in group if self.processes[n].exited() is None]
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                for proc in procs:
                    if proc.exited() is None:
                        proc.stopping = True
                        self._signal(proc, sig)
                deadline = time.monotonic() + self.stop_timeout_s
                while time.monotonic() < deadline and any(p.exited() is None for p in procs):
                    time.sleep(0.05)
                if all(p.exited() is not None for p in procs):
                    break
                if sig is not signal.SIGKILL:
                    log.warning("%s still running after %s; escalating",
                                ", ".join(p.spec.name for p in procs if p.exited() is None), sig.name)
        if self._liveliness_sub is not None:
            self._liveliness_sub.undeclare()
            self._liveliness_sub = None
        if self._session is not None:
            self._session.close()
            self._session = None
        for f in self._logs.values():
            f.close()
        self._logs.clear()

    @staticmethod
    def _signal(proc: ManagedProcess, sig: signal.Signals) -> None:
        if proc.popen is None:
            return
        try:
            os.kill(proc.popen.pid, sig)  # by PID: only processes this supervisor started
        except ProcessLookupError:
            pass
