"""Supervisor: starts the stack's processes group by group and stops them in reverse order.

Start-up: each group's processes are spawned, then the supervisor waits for every one of them to
declare its liveliness token (``@alive/<name>``) before starting the next group. A process that exits
or does not come alive in time fails the start-up with an error naming it and quoting its log.

Running: a process that exits unexpectedly is restarted with exponential backoff if its profile
allows it; a hardware process is never restarted: its loss is reported and the stack is stopped.
A frozen process loses its liveliness token after the lease; that is reported too.

Shutdown (Ctrl-C or :meth:`Supervisor.stop`): groups in reverse order, so the planner stops first and
the controller, on its way out, commands zero before the drivers stop; each process gets SIGINT,
then SIGTERM, then SIGKILL if it does not exit in time. Only processes that were started are waited for.

Faults: each child runs in its own process group with a parent-death signal (SIGTERM), so the stack
ends with the supervisor even if it is SIGKILLed. A run id (``HTMPC_RUN_ID`` in the children's
environment, a chunk of their token keys) keeps another stack's tokens from passing our gates, and a
router port that is taken (by an old stack or anything else) is refused before anything starts.
Ctrl-C works at any moment of the start-up.

Device faults: the supervisor follows the NodeStatus of its ``hardware: true`` processes and reports each
device fault they name (``detail``: a protective stop, a silent wheel driver, in the device's words) and its
end in :attr:`Supervisor.reports` and its log; the controller, following the same statuses, stops the robot.

Several machines (a profile with ``hosts:``, docs/DEPLOYMENT.md): ``Supervisor(profile, ..., host=NAME)`` runs
that host's share only, its router first. It still walks every group in order: a group's processes on the other
hosts are awaited by their liveliness tokens (whatever their run id: each host's supervisor has its own), so a
host's controller starts only once the robot's drivers answer, across the network. It follows the NodeStatus of
every hardware process of the profile and reports a process of another host whose token goes (that host, or the
link to it, is down) and comes back.
"""

from __future__ import annotations

import logging
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import IO, Any

import zenoh

from htmpc_stack.deployment import ROUTER_MODULE
from htmpc_stack.keys import PREFIX, RUN_ID_ENV, Keys, new_run_id
from htmpc_stack.messages import MessageError, NodeStatus, decode
from htmpc_stack.processes import (
    PREFLIGHT_TIMEOUT_S,
    ManagedProcess,
    accepts_connections,
    child_setup,
    kill_leftovers,
    port_in_use,
    preflight_problems,
    stack_on,
    stop_processes,
    tail,
    write_json,
)
from htmpc_stack.profile import Profile
from htmpc_stack.profile_recorder import RECORDER_MODULE
from htmpc_stack.zconfig import open_session, parse_endpoint
from stackbase.errors import StackError

log = logging.getLogger(__name__)


class StartupError(StackError, RuntimeError):
    """A process failed to start; ``process`` names it."""

    def __init__(self, process: str, message: str) -> None:
        super().__init__(f"{process}: {message}")
        self.process = process


class StartupInterrupted(StartupError):
    """SIGINT or SIGTERM arrived during start-up; what had started has been stopped."""

    def __init__(self, signum: signal.Signals, waiting: str) -> None:
        super().__init__(waiting, f"start-up interrupted by {signum.name}; the processes started so far "
                                  "have been stopped")
        self.signum = signum


PROGRESS_LOGGER = "htmpc_stack.supervisor.progress"
"""Start-up progress for people (one line per group, the compiler's work, long waits): the CLI prints it."""
progress = logging.getLogger(PROGRESS_LOGGER)

PROGRESS_LINE = re.compile(r"\bcompiling\b")
"""Log lines of a starting process relayed as progress: the controller's first build (``htmpc.codegen``)."""

class Supervisor:
    """Runs the processes of a :class:`Profile`.

    Args:
        profile: the loaded profile.
        log_dir: one ``<name>.log`` per process is written here, fresh for each run (the previous run's
            is kept as ``<name>.log.1``); ``run.json`` lists the run id and the PID of every process.
        startup_timeout_s: per group, time to wait for every liveliness token [s].
        stop_timeout_s: per escalation step at shutdown (SIGINT, then SIGTERM, then SIGKILL) [s].
        progress_period_s: while a group is starting, say every this often what it still waits for [s].
        preflight: check the whole profile (:meth:`check_profile`) before starting anything.
        host: with a profile of several ``hosts:``, the one whose share this supervisor runs (required there).
        await_all_groups: on several hosts, wait at start-up for every group of the profile, not only up to the
            last group with a process of this host (``demo --host``: "stack up" means the whole stack).
    """

    def __init__(self, profile: Profile, log_dir: Path, startup_timeout_s: float = 120.0,
                 stop_timeout_s: float = 5.0, progress_period_s: float = 15.0, preflight: bool = True, *,
                 host: str | None = None, await_all_groups: bool = False) -> None:
        self.profile = profile
        self.host = profile.check_host(host)
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.startup_timeout_s = startup_timeout_s
        self.stop_timeout_s = stop_timeout_s
        self.progress_period_s = progress_period_s
        self.preflight = preflight
        self.keys = Keys(profile.robot)
        self.run_id = new_run_id()
        """Carried by the liveliness tokens of this run's processes (``@alive/<name>/<run_id>``)."""
        self.processes: dict[str, ManagedProcess] = {
            name: ManagedProcess(profile.process(name), self.log_dir / f"{name}.log")
            for group in profile.groups for name in group if profile.host_of(name) == self.host
        }
        """This host's processes (every process on one machine)."""
        self.groups: tuple[tuple[str, ...], ...] = self._gated_groups(await_all_groups)
        """The groups the start-up walks: the profile's, up to the last with a process of this host (or all)."""
        self.remote_alive: dict[str, set[str]] = {}
        """Each process of another host that answers now: the keys of its liveliness tokens (any run)."""
        self.failure: str | None = None
        """Set when the stack lost a process it may not restart; the caller should stop."""
        self.reports: list[str] = []
        self._lock = threading.Lock()
        self._alive_changed = threading.Condition(self._lock)
        self._session: zenoh.Session | None = None
        self._liveliness_sub: zenoh.Subscriber | None = None
        self._status_subs: list[zenoh.Subscriber] = []
        self._device_faults: dict[str, str | None] = {}  # hardware process -> its device fault now
        self._logs: dict[str, IO[bytes]] = {}
        self._interrupted: signal.Signals | None = None  # set by signal handlers: no locks there
        self._started = False
        self._stopping = False
        self._child_setup = child_setup(os.getpid())

    def _gated_groups(self, await_all: bool) -> tuple[tuple[str, ...], ...]:
        groups = self.profile.groups
        if await_all or self.host is None:
            return groups
        last = max((i for i, g in enumerate(groups) if any(n in self.processes for n in g)), default=-1)
        return groups[:last + 1]

    def _remote(self, group: tuple[str, ...]) -> list[str]:
        """The processes of ``group`` on other hosts that the start-up waits for (a recorder is optional: each
        host may run without it)."""
        return [n for n in group if n not in self.processes and self.profile.process(n).module != RECORDER_MODULE]

    # ----------------------------------------------------------------------------------------------
    def _report(self, message: str, level: int = logging.WARNING) -> None:
        log.log(level, message)
        with self._lock:
            self.reports.append(message)

    def _open_log(self, proc: ManagedProcess) -> IO[bytes]:
        """The process's log: a fresh file at its first start in this run, appended to on restarts."""
        if proc.spec.name not in self._logs:
            if proc.log_path.exists():
                proc.log_path.replace(proc.log_path.with_name(proc.log_path.name + ".1"))
            self._logs[proc.spec.name] = open(proc.log_path, "ab")  # noqa: SIM115  (open for the run)
        return self._logs[proc.spec.name]

    def _spawn(self, proc: ManagedProcess) -> None:
        spec = proc.spec
        cmd = [sys.executable, "-m", spec.module, "--profile", str(self.profile.path), "--name", spec.name]
        logfile = self._open_log(proc)
        logfile.write(f"--- supervisor: run {self.run_id}: starting {' '.join(cmd)}\n".encode())
        logfile.flush()
        proc.log_offset = proc.relayed_offset = logfile.tell()
        env = {**os.environ, RUN_ID_ENV: self.run_id}
        # Its own process group, outside the terminal's: Ctrl-C reaches only us, and stop() can signal
        # whatever the process itself started (the C compiler). The parent-death signal ends it with us.
        proc.popen = subprocess.Popen(cmd, stdout=logfile, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                      env=env, process_group=0, preexec_fn=self._child_setup)
        proc.stopping = False
        proc.alive = False
        if spec.nice:
            try:
                os.setpriority(os.PRIO_PROCESS, proc.popen.pid, spec.nice)
            except OSError as exc:
                self._report(f"{spec.name}: cannot set niceness {spec.nice} ({exc}); it runs at the default priority")
        log.info("started %s (pid %d), log %s", spec.name, proc.popen.pid, proc.log_path)
        self._write_run_file()

    def _write_run_file(self) -> None:
        """``run.json`` in the log folder: the run id, our PID and each process's PID (= its process group)."""
        doc: dict[str, Any] = {
            "run_id": self.run_id, "supervisor_pid": os.getpid(), "host": self.host,
            "router": self.profile.router_endpoint(self.host), "profile": str(self.profile.path),
            "processes": {n: p.pid for n, p in self.processes.items() if p.pid is not None},
        }
        write_json(self.log_dir / "run.json", doc)

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            name = self.keys.node_of_run(key, self.run_id)
        except ValueError:
            self._on_remote_liveliness(key, sample.kind == zenoh.SampleKind.PUT)
            return
        if name not in self.processes:
            return
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            proc = self.processes[name]
            was_alive, proc.alive = proc.alive, alive
            self._alive_changed.notify_all()
        if was_alive and not alive and not proc.stopping and proc.exited() is None:
            routers = [p for p in self.processes.values() if p.spec.module == ROUTER_MODULE and p.spec.name != name]
            why = " (this host's router is down)" if any(not p.running for p in routers) else " (frozen?)"
            self._report(f"{name} lost its liveliness token but its process still runs{why}")

    def _on_remote_liveliness(self, key: str, alive: bool) -> None:
        """A token of any run (several hosts): follow the processes of the other hosts."""
        head = f"{self.keys.root}/@alive/"
        if not key.startswith(head):
            return
        name = key[len(head):].split("/", 1)[0]
        if name in self.processes or name not in self.profile.processes:
            return
        with self._lock:
            keys = self.remote_alive.setdefault(name, set())
            was = bool(keys)
            (keys.add if alive else keys.discard)(key)
            now = bool(keys)
            self._alive_changed.notify_all()
        if self._stopping:
            return
        if was and not now:
            host = self.profile.host_of(name)
            self._report(f"{name} (host {host}) lost its liveliness token: {host} or the link to it is down, or the "
                         "process ended")
        elif now and not was and self._started:
            self._report(f"{name} (host {self.profile.host_of(name)}) answers again", logging.INFO)

    def _open_session(self) -> None:
        if self._session is None:
            self._session = open_session(self.profile.tool_session(self.host))
            # Several hosts: every token of the robot (any run), for the other hosts' processes; else this run's.
            selector = f"{self.keys.root}/@alive/**" if self.host is not None else self.keys.run_alive(self.run_id)
            self._liveliness_sub = self._session.liveliness().declare_subscriber(
                selector, self._on_liveliness, history=True)
            hardware = [name for group in self.profile.groups for name in group
                        if self.profile.process(name).hardware and (self.host is not None or name in self.processes)]
            self._status_subs = [self._session.declare_subscriber(self.keys.status(name), self._on_status)
                                 for name in hardware]

    def _on_status(self, sample: zenoh.Sample) -> None:
        """A hardware process's NodeStatus (Zenoh's thread): report each new device fault and its end."""
        try:
            status = decode(sample.payload.to_bytes(), NodeStatus)
        except MessageError:
            return
        detail = status.detail if status.state == "degraded" else None
        with self._lock:
            before = self._device_faults.get(status.node)
            self._device_faults[status.node] = detail
        if detail is not None and detail != before:
            self._report(f"{status.node} reports a device fault: {detail}", logging.ERROR)
        elif detail is None and before is not None:
            self._report(f"{status.node}: device fault cleared ({before})")

    @property
    def session(self) -> zenoh.Session:
        """The supervisor's own Zenoh session (a peer of the profile's router; a client of its host's router in
        client mode, with the operator's certificate when security is on)."""
        self._open_session()
        assert self._session is not None
        return self._session

    # ----------------------------------------------------------------------------------------------
    def check_profile(self) -> None:
        """Check every process's settings and the files they name (:mod:`htmpc_stack.preflight`) before
        anything starts; raise :class:`StartupError` quoting every problem found."""
        progress.info("checking the profile, the node settings and the files they name...")
        try:
            problems = preflight_problems(self.profile.path, self.host, PREFLIGHT_TIMEOUT_S)
        except subprocess.TimeoutExpired as exc:
            raise StartupError("profile check", f"no answer within {PREFLIGHT_TIMEOUT_S:g} s") from exc
        if problems is not None:
            raise StartupError("profile check", f"nothing was started:\n{problems}")

    def check_router_port(self) -> None:
        """Refuse to start a router on a taken port: raise :class:`StartupError` saying who holds it.

        Only for a profile that runs its own router (a process of module ``htmpc_stack.router``) on this host;
        each endpoint it listens on is checked.
        """
        routers = [p.spec.name for p in self.processes.values() if p.spec.module == ROUTER_MODULE]
        if not routers:
            return
        for endpoint in self.profile.listen_endpoints(self.host):
            error = port_in_use(endpoint)
            if error is None:
                continue
            tokens = stack_on(self.profile.tool_session(self.host, scouting_delay_ms=0))
            if tokens:
                names = ", ".join(key.removeprefix(f"{PREFIX}/") for key in tokens[:12])
                raise StartupError(routers[0], f"another stack answers on {endpoint} (alive: {names}); stop it "
                                               "first (Ctrl-C in its terminal) or give this profile another router "
                                               "port; nothing was started")
            raise StartupError(routers[0], f"{endpoint} is already in use ({error.strerror}) by a program that is not "
                                           "an htmpc stack; free the port or give this profile another router port; "
                                           "nothing was started")

    def start(self, *, handle_signals: bool = True) -> None:
        """Start every group in order, each gated on the liveliness of the previous one.

        Raises :class:`StartupError` naming the first process that failed; what had started is stopped.
        With ``handle_signals`` and on the main thread, SIGINT and SIGTERM abort the start-up at any
        moment (:class:`StartupInterrupted`); handlers installed before are called as well, so a
        caller's own stop flag is set too.
        """
        previous: dict[signal.Signals, Any] = {}
        if handle_signals and threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                previous[signum] = signal.signal(signum, self._signal_handler(signal.getsignal(signum)))
        try:
            if self.preflight:
                self.check_profile()
                self._check_interrupted(("the profile check",))
            self.check_router_port()
            for group in self.groups:
                self._check_interrupted(group)
                began = time.monotonic()
                own = [n for n in group if n in self.processes]
                remote = self._remote(group)
                if own:
                    progress.info("starting %s...", ", ".join(own))
                if remote:
                    progress.info("waiting for %s on %s...", ", ".join(remote),
                                  ", ".join(sorted({str(self.profile.host_of(n)) for n in remote})))
                for name in own:
                    self._spawn(self.processes[name])
                if self._session is None and self.profile.client_mode:
                    self._wait_for_router(group)
                self._open_session()
                self._wait_alive(group)
                progress.info("%s up (%.1f s)", ", ".join(group), time.monotonic() - began)
            self._started = True
        except BaseException:
            self.stop()
            raise
        finally:
            for signum, handler in previous.items():
                signal.signal(signum, handler)

    def _signal_handler(self, chained: Any) -> Callable[[int, FrameType | None], None]:
        def handler(signum: int, frame: FrameType | None) -> None:
            self._interrupted = signal.Signals(signum)  # only a flag: the wait loop sees it within 0.2 s
            if callable(chained) and chained is not signal.default_int_handler:
                chained(signum, frame)
        return handler

    def interrupt(self) -> None:
        """Abort a start-up under way (from another thread or a signal handler)."""
        self._interrupted = signal.SIGINT

    def _check_interrupted(self, group: tuple[str, ...]) -> None:
        if self._interrupted is not None:
            raise StartupInterrupted(self._interrupted, ", ".join(group))

    def _wait_alive(self, group: tuple[str, ...]) -> None:
        began = time.monotonic()
        deadline = began + self.startup_timeout_s
        next_note = began + self.progress_period_s
        own = [n for n in group if n in self.processes]
        remote = self._remote(group)
        while True:
            with self._lock:
                exited = [(n, code) for n in own if (code := self.processes[n].exited()) is not None]
                waiting = [n for n in own if not self.processes[n].alive]
                absent = [n for n in remote if not self.remote_alive.get(n)]
            if exited:
                name, code = exited[0]
                proc = self.processes[name]
                raise StartupError(name, f"exited with code {code} during start-up; its output ends:\n"
                                         f"{tail(proc.log_path, offset=proc.log_offset)}")
            if not waiting and not absent:
                return
            self._check_interrupted(group)
            self._relay_progress(waiting)
            now = time.monotonic()
            if now >= deadline:
                if not waiting:
                    host = self.profile.host_of(absent[0])
                    raise StartupError(absent[0], f"(host {host}) not alive after {self.startup_timeout_s:.0f} s: is "
                                                  f"htmpc-stack up --host {host} running there, and its router linked "
                                                  "to this one? (its own log says more)")
                proc = self.processes[waiting[0]]
                raise StartupError(waiting[0], f"not alive after {self.startup_timeout_s:.0f} s; its output ends:\n"
                                               f"{tail(proc.log_path, offset=proc.log_offset)}")
            if now >= next_note:
                next_note += self.progress_period_s
                if waiting:
                    last = tail(self.processes[waiting[0]].log_path, 1, self.processes[waiting[0]].log_offset)
                    progress.info("  still waiting for %s (%.0f s); %s's last output: %s",
                                  ", ".join(waiting + absent), now - began, waiting[0], last)
                else:
                    progress.info("  still waiting for %s on the other hosts (%.0f s)", ", ".join(absent),
                                  now - began)
            with self._lock:
                self._alive_changed.wait(min(deadline - now, 0.2))

    def _wait_for_router(self, group: tuple[str, ...]) -> None:
        """Client mode: wait until this host's router accepts connections (a client's session, unlike a peer's,
        does not open before its router listens) or a process of ``group`` exits (then :meth:`_wait_alive` says
        why)."""
        parts = parse_endpoint(self.profile.router_endpoint(self.host))
        deadline = time.monotonic() + self.startup_timeout_s
        while time.monotonic() < deadline:
            self._check_interrupted(group)
            if any(self.processes[n].exited() is not None for n in group if n in self.processes):
                return
            if accepts_connections(parts.host, parts.port):
                return
            time.sleep(0.1)

    def _relay_progress(self, names: list[str]) -> None:
        """Relay the new progress lines (:data:`PROGRESS_LINE`) of the processes still starting."""
        for name in names:
            for line in self.processes[name].new_log_lines():
                if PROGRESS_LINE.search(line):
                    _, _, message = line.partition(": ")
                    progress.info("  %s: %s", name, message or line)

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
        """Stop the processes group by group in reverse order (SIGINT, SIGTERM, SIGKILL).

        Only processes that were started and still run are waited for; at the end, whatever is left
        in their process groups (e.g. a compiler the controller had started) is killed.
        """
        self._stopping = True
        for group in reversed(self.profile.groups):
            procs = [self.processes[n] for n in group if n in self.processes and self.processes[n].running]
            if not procs:
                continue
            stop_processes(procs, self.stop_timeout_s)
        kill_leftovers(self.processes.values())
        if self._liveliness_sub is not None:
            self._liveliness_sub.undeclare()
            self._liveliness_sub = None
        for sub in self._status_subs:
            sub.undeclare()
        self._status_subs = []
        if self._session is not None:
            self._session.close()
            self._session = None
        for f in self._logs.values():
            f.close()
        self._logs.clear()
