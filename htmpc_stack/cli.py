"""``htmpc-stack``: run the distributed stack from a profile.

    htmpc-stack up   --profile profiles/sim.yaml    start every group, run until Ctrl-C
    htmpc-stack up   --profile P --host robot       several machines: this machine's share (docs/DEPLOYMENT.md)
    htmpc-stack demo [--profile profiles/sim.yaml]  the delivery mission end to end, then a summary
    htmpc-stack demo --profile P --host operator    several machines: this one's share, then the mission's summary
    htmpc-stack demo --say "deliver to Yellow, Red, then Blue"   an instruction instead of the mission file
    htmpc-stack demo --arch both [--say ...]        HT-Arch, then ST-Arch: the ST/HT mission-time ratio
    htmpc-stack bench [--duration 120] [--control-rate 50[,100]] [--record] [--json]
                                                    state-to-command latency, overhead, deadline misses
    htmpc-stack bench --hosts [--duration 30]       the same on one host and across two (network namespaces),
                                                    open and with TLS and access control
    htmpc-stack info FILE.mcap                      channels, counts, time range, metadata, truncated?
    htmpc-stack bench-driver [--duration 30] [--steps N] [--json]
                                                    UR10 driver: rtde backend beside sim, command -> motion;
                                                    Ridgeback: CAN frames/s and bus load beside Clearpath's
    htmpc-stack check --profile P                   ask every configured device what it is; move nothing
    htmpc-stack inject --profile P EMULATOR FAULT    inject a fault into a running emulator
    htmpc-stack replay FILE [--speed X] [--start S] [--end S] [--topics a,b] [--loop] [--only state/,mocap/]
                                                    a recording's messages back on the bus (docs/REPLAY.md)
    htmpc-stack compare A B [--tol FIELD=VALUE ...] [--topics a,b]
                                                    two recordings, key by key, matched by stamp
    htmpc-stack plot FILE [--out DIR]               a recording's errors, path, solve times, misses as PNGs
    htmpc-stack say "deliver to Yellow, Red, then Blue" --profile P
                                                    an instruction to the running planner: its plan, then its
                                                    progress until done (exit 0) or refused/stopped (1)
    htmpc-stack event "ball taken" --profile P       a named event: ends a task held until it
    htmpc-stack plan pause|resume|abort --profile P  pause (the robot brakes), resume or abort the running plan
                                                    (resume also ends a driver's or the controller's hold)
    htmpc-stack certs --out DIR [--host NAME=ADDR[,ADDR]]...
                                                    a CA and a certificate per role and per host's router

A profile is a file, or a bare name found in profiles/ (``--profile hil`` is ``profiles/hil.yaml``). With a
profile of several ``hosts:``, every command that joins the bus says which machine it runs on (``--host NAME``,
or the environment variable ``HTMPC_HOST``).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path
from types import FrameType
from typing import Any

from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    HOLD_PREFIX,
    PLAN_COMMANDS,
    ControllerStatus,
    Instruction,
    Message,
    MessageError,
    NodeStatus,
    PlanAnnouncement,
    PlanCommand,
    PlanEvent,
    PlanProgress,
    StateEpoch,
    TaskWindow,
    decode,
    is_hold_task,
)
from htmpc_stack.profile import (
    DEFAULT_RECORD_DIR,
    RECORD_DIR_ENV,
    Profile,
    derive_profile,
    load_profile,
    recording_files,
    recording_profile,
)
from htmpc_stack.supervisor import PROGRESS_LOGGER, StartupError, StartupInterrupted, Supervisor
from stackbase.errors import ConfigError

PROFILES_DIR = Path(__file__).resolve().parent.parent / "profiles"
DEFAULT_PROFILE = PROFILES_DIR / "sim.yaml"
HOST_ENV = "HTMPC_HOST"
"""The machine a command runs on, for a profile of several hosts, when ``--host`` is not given."""
log = logging.getLogger("htmpc-stack")


def add_host_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default=os.environ.get(HOST_ENV) or None,
                        help=f"with a profile of several hosts: the one this machine is (default ${HOST_ENV})")


def profile_path(text: str) -> str:
    """An argparse type: a profile file, or a bare name (no directory, no suffix) of one in ``profiles/``."""
    path = Path(text)
    if not path.exists() and path.parent == Path(".") and not path.suffix:
        named = PROFILES_DIR / f"{text}.yaml"
        if named.exists():
            return str(named)
        known = ", ".join(sorted(p.stem for p in PROFILES_DIR.glob("*.yaml")))
        raise argparse.ArgumentTypeError(f"no profile file {text!r} and no profiles/{text}.yaml (known: {known})")
    return text


class MissionMonitor:
    """Follows plan/progress, ctrl/status, node status and the state epochs during a mission (supervisor's
    session); restarts and the planner's decisions are collected in :attr:`events`."""

    def __init__(self, supervisor: Supervisor) -> None:
        keys = Keys(supervisor.profile.robot)
        self.progress: PlanProgress | None = None
        self.started_at: float | None = None
        self.finished_at: float | None = None
        self.task_errors: dict[str, float] = {}
        self.tasks: dict[str, tuple[str, float, int]] = {}
        """Each task seen in a window: (kind, tolerance [m], plan index); base holds are no plan tasks."""
        self.planner_checks: dict[str, tuple[float | None, str | None]] = {}
        """Each task's last (position error to its goal [m], what kept it from completing) while it was the
        planner's active task (PlanProgress): what its completion checks."""
        self.controller: ControllerStatus | None = None
        self.nodes: dict[str, NodeStatus] = {}
        self.details: dict[str, str] = {}  # each node's last NodeStatus detail
        self.rejected = 0
        self.state_delays_ms: list[float] = []
        """Per control step that waited for a state sample: its arrival at the controller minus its stamp [ms]."""
        self.epochs: dict[str, str] = {}
        """The epoch of each source of state."""
        self.events: list[str] = []
        """Restarts of sources of state and what the planner did about them, in order, for people."""
        self._resuming = False
        self._holding: set[str] = set()  # nodes that hold the robot until an operator resumes
        self._lock = threading.Lock()
        session = supervisor.session
        self._subs = [
            session.declare_subscriber(keys.plan_progress, self._on(PlanProgress, self._progress)),
            session.declare_subscriber(keys.plan_tasks, self._on(TaskWindow, self._window)),
            session.declare_subscriber(keys.ctrl_status, self._on(ControllerStatus, self._status)),
            session.declare_subscriber(keys.all_status, self._on(NodeStatus, self._node)),
            session.declare_subscriber(keys.all_state_epochs, self._on(StateEpoch, self._epoch)),
        ]

    def _on(self, cls, handler):
        def callback(sample) -> None:
            try:
                msg = decode(bytes(sample.payload), cls)
            except MessageError:
                self.rejected += 1
                return
            with self._lock:
                handler(msg)
        return callback

    def _progress(self, msg: PlanProgress) -> None:
        if self.started_at is None:
            self.started_at = time.monotonic()
        before = self.progress
        if msg.stopped is not None and (before is None or before.stopped is None):
            self.events.append(f"planner: {msg.stopped}")
        elif msg.stopped is None and before is not None and msg.restarts > before.restarts:
            self.events.append("planner: holding still until the new state arrives, then resuming from it")
            self._resuming = True
        self.progress = msg
        if msg.task_id is not None and (msg.error_m is not None or msg.blocked_by is not None):
            self.planner_checks[msg.task_id] = (msg.error_m, msg.blocked_by)
        if msg.done and self.finished_at is None:
            self.finished_at = time.monotonic()

    def _window(self, msg: TaskWindow) -> None:
        if self._resuming and msg.tasks:
            self._resuming = False
            self.events.append(f"planner: mission resumed at {msg.tasks[0].id}, window re-anchored at the new state")
        plan_tasks = [task for task in msg.tasks if not is_hold_task(task.id)]
        for i, task in enumerate(plan_tasks):
            self.tasks[task.id] = (task.kind, task.tolerance_m, msg.l_o + i)

    def _status(self, msg: ControllerStatus) -> None:
        self.controller = msg
        if msg.trigger_received_ns and msg.source_stamp_ns:
            self.state_delays_ms.append((msg.trigger_received_ns - msg.source_stamp_ns) / 1e6)
        for task_id, err in zip(msg.window_ids, msg.task_errors_m, strict=False):
            if not is_hold_task(task_id):
                self.task_errors[task_id] = err  # the last error seen while the task was in the window

    def _node(self, msg: NodeStatus) -> None:
        self.nodes[msg.node] = msg
        if msg.detail is not None:
            self.details[msg.node] = msg.detail
        holding = msg.state == "degraded" and msg.detail is not None and msg.detail.startswith(HOLD_PREFIX)
        if holding and msg.node not in self._holding:  # a device fault of the stack's own making: say it now
            self._holding.add(msg.node)
            self.events.append(f"{msg.node} {msg.detail}")
        elif not holding and msg.node in self._holding and msg.state == "running":
            self._holding.discard(msg.node)
            self.events.append(f"{msg.node}: resumed by the operator")

    def _epoch(self, msg: StateEpoch) -> None:
        known = self.epochs.get(msg.source)
        self.epochs[msg.source] = msg.epoch
        if known is not None and known != msg.epoch:
            self.events.append(f"{msg.source} restarted: {msg.reason} (epoch {msg.epoch})")

    @property
    def stopped(self) -> str | None:
        """Why the planner stopped the mission, or None."""
        return None if self.progress is None else self.progress.stopped

    def new_events(self, seen: int) -> list[str]:
        """The events after the first ``seen``."""
        with self._lock:
            return self.events[seen:]

    @property
    def done(self) -> bool:
        """The plan is done (an idle planner, with no plan, is not)."""
        return self.progress is not None and self.progress.done and self.progress.phase != "idle"

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()

    def summary(self) -> dict:
        with self._lock:
            wall = None
            if self.started_at is not None:
                wall = (self.finished_at or time.monotonic()) - self.started_at
            ctrl = self.controller
            done_before = self.progress.l_o if self.progress else 0
            tasks = {}
            for task_id in dict.fromkeys([*self.tasks, *self.task_errors]):
                kind, tolerance, index = self.tasks.get(task_id, (None, None, None))
                planner_error, blocked = self.planner_checks.get(task_id, (None, None))
                done = index is not None and index < done_before
                tasks[task_id] = {"kind": kind, "last_error_m": self.task_errors.get(task_id),
                                  "planner_error_m": planner_error, "tolerance_m": tolerance, "done": done,
                                  "blocked_by": None if done else blocked}
            misses: dict[str, dict[str, Any]] = {
                n: {"loop": s.deadline_misses, "loop_rate_hz": s.rate_hz} for n, s in sorted(self.nodes.items())}
            if ctrl is not None:
                misses.setdefault("htmpc", {})["control_thread"] = ctrl.deadline_misses
            return {
                "finished": self.done,
                "tasks_done": done_before,
                "tasks_total": self.progress.n_tasks if self.progress else None,
                "stopped": self.stopped,
                "events": list(self.events),
                # The planner's own account, on the stack clock: simulated time in lockstep.
                "mission_time_s": self.progress.elapsed_s if self.progress else None,
                "wall_time_s": wall,
                # The controller's last report while each task was in the window (10 Hz), to the reference at
                # that instant (a base pose task: |(x, y, yaw)| mixed): a task that completed can show a little
                # more than its tolerance. Each task's planner_error_m and blocked_by are what its completion
                # checks (PlanProgress), the last while it was the active task.
                "task_errors_m": dict(self.task_errors),
                "tasks": tasks,
                "controller": None if ctrl is None else {
                    "fallbacks": ctrl.fallback_count, "last_fallback": ctrl.last_fallback,
                    "deadline_misses": ctrl.deadline_misses, "last_solve_ms": ctrl.solve_time_ms,
                },
                # The age of the state sample each control step waited for, on its arrival at the controller: the
                # transport from the robot (across machines, plus their clocks' offset).
                "state_delay_ms": _median_p99(self.state_delays_ms),
                # Ticks that overran their period since start: "loop" from each node's NodeStatus (its
                # main loop; htmpc's is the command loop), "control_thread" from ControllerStatus.
                "deadline_misses": misses,
                "node_deadline_misses": {n: s.deadline_misses for n, s in sorted(self.nodes.items())},
                "node_dropped_messages": {n: s.dropped_messages for n, s in sorted(self.nodes.items())},
                # Each node's last reason for being degraded (a device fault in its own words), if it gave one.
                "node_last_detail": dict(sorted(self.details.items())),
            }


def _median_p99(values: list[float]) -> dict[str, float | int | None]:
    """Median, 99th percentile (nearest rank) and count of ``values``; None figures if empty."""
    ordered = sorted(values)
    if not ordered:
        return {"median": None, "p99": None, "n": 0}
    n = len(ordered)
    median = ordered[n // 2] if n % 2 else 0.5 * (ordered[n // 2 - 1] + ordered[n // 2])
    return {"median": median, "p99": ordered[min(n - 1, math.ceil(0.99 * n) - 1)], "n": n}


def profile_backends(profile: Profile) -> dict[str, str]:
    """The ``backend`` setting of each process that has one (the drivers and the motion-capture bridge)."""
    return {name: str(profile.process(name).settings["backend"]) for group in profile.groups for name in group
            if "backend" in profile.process(name).settings}


def format_summary(summary: dict) -> list[str]:
    """The demo's summary for people, one string per line."""
    total = summary["tasks_total"]
    lines = [f"mission {'completed' if summary['finished'] else 'NOT completed'}: "
             f"{summary['tasks_done']}/{'?' if total is None else total} tasks in "
             f"{summary['mission_time_s'] or 0.0:.1f} s of stack time ({summary['wall_time_s'] or 0.0:.1f} s wall)"]
    backends = summary.get("backends")
    if backends:
        lines.append("  backends: " + ", ".join(f"{name} {backend}" for name, backend in backends.items()))
    reports = [r for r in summary.get("supervisor_reports", ()) if "device fault" in r]
    lines.extend(f"  supervisor: {report}" for report in reports)
    stopped = summary.get("stopped")
    if stopped:
        lines.append(f"  stopped by the planner: {stopped}")
    lines.extend(f"  event: {event}" for event in summary.get("events", ()) if event != f"planner: {stopped}")
    if summary["tasks"]:
        lines.append(f"  {'task':<24} {'kind':<9} {'error':>10} {'tolerance':>10}")
        for task_id, t in summary["tasks"].items():
            tol = "?" if t["tolerance_m"] is None else f"{1e3 * t['tolerance_m']:7.1f} mm"
            error = t["last_error_m"]  # a done task: the controller's, to its reference (the planner's last
            if (not t["done"] or t["kind"] == "base_pose" or error is None) and t.get("planner_error_m") is not None:
                error = t["planner_error_m"]  # report is from the tick before it completed); a pose's mixes m, rad
            shown = "?" if error is None else f"{1e3 * error:7.1f} mm"
            state = "done" if t["done"] else "not done"
            if not t["done"] and t.get("blocked_by"):
                state += f": {t['blocked_by']}"
            lines.append(f"  {task_id:<24} {t['kind'] or '?':<9} {shown:>10} {tol:>10}  {state}")
        lines.append("  (error: for a task done, the controller's last report while it was in its window, at its "
                     "control rate; for a task not done and a base pose, the planner's position error to its goal. "
                     "A task is done once every check of its completion holds for its hold time: the position "
                     "within tolerance and, for a base pose, the heading and stopped; a task not done names the "
                     "checks that fail)")
    ctrl = summary["controller"]
    if ctrl is not None:
        last = f" (last: {ctrl['last_fallback']})" if ctrl["last_fallback"] else ""
        lines.append(f"  controller: {ctrl['fallbacks']} fallbacks{last}, last solve {ctrl['last_solve_ms']:.1f} ms")
    delay = summary.get("state_delay_ms") or {}
    if delay.get("n"):
        lines.append(f"  state delay to the controller (arrival - stamp): median {delay['median']:.1f} ms, p99 "
                     f"{delay['p99']:.1f} ms over {delay['n']} control steps")
    parts = []
    for node, m in summary["deadline_misses"].items():
        if "loop" not in m:
            parts.append(f"{node} control thread {m['control_thread']}")
            continue
        text = f"{node} {m['loop']}"
        if "control_thread" in m:
            text += f" in its {m['loop_rate_hz']:.0f} Hz command loop, {m['control_thread']} in its control thread"
        parts.append(text)
    lines.append("  deadline misses (ticks that overran their period since start; NodeStatus of each node, "
                 "ControllerStatus for htmpc's control thread):")
    lines.append(f"    {', '.join(parts) if parts else 'no status received'}")
    details = summary.get("node_last_detail", {})
    if details:
        lines.append("  last reason each node gave for being degraded:")
        lines.extend(f"    {node}: {detail}" for node, detail in details.items())
    return lines


class StopFlag:
    """Set by SIGINT/SIGTERM. A handler only assigns an attribute: it takes no lock, so it cannot deadlock
    with the main thread it interrupts."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def install(self) -> StopFlag:
        if threading.current_thread() is not threading.main_thread():
            return self  # signals reach the main thread only (a test running a command on another thread)
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, self._handler)
        return self

    def _handler(self, signum: int, _frame: FrameType | None) -> None:
        self.signum = signum

    def is_set(self) -> bool:
        return self.signum is not None


def _install_stop_handler(stop: threading.Event) -> None:
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())


def _share(supervisor: Supervisor) -> str:
    """``the stack`` or ``host NAME's share of the stack``, for people."""
    return "the stack" if supervisor.host is None else f"host {supervisor.host}'s share of the stack"


def cmd_up(args: argparse.Namespace) -> int:
    profile = recording_profile(load_profile(args.profile), record=not args.no_record)
    supervisor = Supervisor(profile, Path(args.log_dir), startup_timeout_s=args.startup_timeout, host=args.host)
    stop = StopFlag().install()
    print(f"starting {_share(supervisor)} from {profile.path} (logs in {args.log_dir}, run {supervisor.run_id})...",
          flush=True)
    supervisor.start()
    print(f"{'stack' if supervisor.host is None else supervisor.host} up ({', '.join(supervisor.processes)}); logs in "
          f"{args.log_dir}; Ctrl-C stops it", flush=True)
    try:
        supervisor.run_until(stop.is_set)
    finally:
        print("stopping (reverse order)...", flush=True)
        supervisor.stop()
    for path in recording_files(profile, supervisor.run_id):
        print(f"recording: {path}", flush=True)
    if supervisor.failure:
        print(f"htmpc-stack: {supervisor.failure}", file=sys.stderr)
        return 1
    return 0


SAY_PROFILE = "demo-say-profile.yaml"
"""The profile ``demo --say`` runs: the user's, with the planner's ``instruction`` set, in the log folder."""


def say_profile(profile: Profile, text: str, log_dir: Path, *, backend: str, architecture: str) -> Profile:
    """``profile`` with its planner planning ``text`` at start instead of running its mission file. Every process
    reads its settings from the profile file, so the copy is written to ``log_dir`` (:data:`SAY_PROFILE`)."""
    planner = next((n for n, p in profile.processes.items() if p.module == "planner.node"), None)
    if planner is None:
        raise ConfigError(f"{profile.path}: no planner process (module planner.node) to give the instruction to")
    log_dir.mkdir(parents=True, exist_ok=True)
    return derive_profile(profile.path, log_dir / SAY_PROFILE, settings={
        planner: {"instruction": text, "backend": backend, "architecture": architecture}})


def _print_say_plan(profile: Profile, text: str, backend: str, architecture: str, out: Any) -> int:
    """Plan ``text`` here first, in the planner's scene, and print it: an instruction that cannot be planned
    fails before anything starts (exit 1)."""
    from planner.language.cli import say_dry_run  # noqa: PLC0415  (planner.language, only for --say)

    planner = next(p for p in profile.processes.values() if p.module == "planner.node")
    scene = str(planner.settings.get("scene", "delivery"))
    if "/" not in scene and not scene.endswith((".yaml", ".yml")):
        scene = str(Path(__file__).resolve().parent.parent / "planner" / "scenes" / f"{scene}.yaml")
    stdout = sys.stdout
    sys.stdout = out
    try:
        return say_dry_run(text, scene, backend, architecture)
    finally:
        sys.stdout = stdout


DELIVERY_INSTRUCTION = "deliver to Red, Blue, then Yellow"
"""What ``demo --arch both`` runs when no ``--say`` is given: one round of the paper's delivery."""
PAPER_DELIVERY_SPEEDUP = 2.3
"""ST-Arch mission time / HT-Arch mission time, delivery to three people, four rounds, on the authors' robot
(paper Sec. VI-D; /work/shared/REFERENCE.md, "Paper headline results")."""
IN_PROCESS_DELIVERY_SPEEDUP = "1.81x with july-2023, 1.20x with published (four rounds, ideal plant)"
"""The same ratio from ``htmpc experiments delivery`` in one process (README, "Experiments")."""


def cmd_demo(args: argparse.Namespace) -> int:
    if args.arch != "both":
        return _demo(args, args.say, args.arch, Path(args.log_dir))[0]
    say = args.say if args.say is not None else DELIVERY_INSTRUCTION
    info = sys.stderr if args.json else sys.stdout
    results: dict[str, dict[str, Any]] = {}
    codes = []
    for arch in ("ht", "st"):
        print(f"--- {arch.upper()}-Arch: {say!r}", file=info, flush=True)
        code, summary = _demo(args, say, arch, Path(args.log_dir) / arch, print_json=False)
        codes.append(code)
        results[arch] = summary
        if summary.get("interrupted"):  # Ctrl-C: no second stack
            results.setdefault("st", {"finished": False, "mission_time_s": None})
            break
    comparison = architecture_comparison(results["ht"], results["st"])
    controller = next((p for p in load_profile(args.profile).processes.values() if p.module == "htmpc.node"), None)
    comparison["controller_params"] = None if controller is None else controller.settings.get("params")
    if args.json:
        print(json.dumps({"instruction": say, "architectures": results, "comparison": comparison}, indent=2))
    else:
        for line in format_comparison(comparison):
            print(line)
    return 0 if all(code == 0 for code in codes) else 1


def architecture_comparison(ht: dict[str, Any], st: dict[str, Any]) -> dict[str, Any]:
    """HT-Arch against ST-Arch from two demo summaries: each mission time [s, stack time] and the ratio ST/HT
    (None unless both missions completed)."""
    both = ht.get("finished") and st.get("finished") and ht.get("mission_time_s")
    return {
        "ht_mission_time_s": ht.get("mission_time_s"), "ht_finished": bool(ht.get("finished")),
        "st_mission_time_s": st.get("mission_time_s"), "st_finished": bool(st.get("finished")),
        "st_over_ht": st["mission_time_s"] / ht["mission_time_s"] if both else None,
        "paper": PAPER_DELIVERY_SPEEDUP, "in_process": IN_PROCESS_DELIVERY_SPEEDUP,
    }


def format_comparison(c: dict[str, Any]) -> list[str]:
    """The comparison of :func:`architecture_comparison` for people."""
    def run(arch: str) -> str:
        time_s = c[f"{arch}_mission_time_s"]
        shown = "?" if time_s is None else f"{time_s:.1f} s"
        return f"{shown}{'' if c[f'{arch}_finished'] else ' (NOT completed)'}"

    ratio = c["st_over_ht"]
    params = c.get("controller_params") or "the node's default"
    return [f"HT-Arch {run('ht')}, ST-Arch {run('st')} of stack time (controller params: {params}): HT-Arch "
            + ("? (both missions must complete)" if ratio is None else f"{ratio:.2f}x") + " faster than ST-Arch "
            f"through the stack; paper {c['paper']}x (four rounds, real robot); in process {c['in_process']}"]


def _demo(args: argparse.Namespace, say: str | None, arch: str, log_dir: Path,
          print_json: bool = True) -> tuple[int, dict[str, Any]]:
    """One demo run (:func:`cmd_demo`): its exit code and summary."""
    info = sys.stderr if args.json else sys.stdout  # with --json, stdout holds the summary only
    profile = load_profile(args.profile)
    what = "the delivery mission"
    if say is not None:
        profile = say_profile(profile, say, log_dir, backend=args.backend, architecture=arch)
        if _print_say_plan(profile, say, args.backend, arch, info) != 0:
            return 1, {"finished": False, "mission_time_s": None}
        what = f"the instruction {say!r}"
    profile = recording_profile(profile, record=not args.no_record)
    supervisor = Supervisor(profile, log_dir, startup_timeout_s=args.startup_timeout, host=args.host,
                            await_all_groups=True)
    stop = StopFlag().install()
    print(f"starting {_share(supervisor)} from {profile.path} (logs in {log_dir}, run {supervisor.run_id})...",
          file=info, flush=True)
    supervisor.start()
    monitor = MissionMonitor(supervisor)
    print(f"stack up; running {what}", file=info, flush=True)
    last_report = 0.0
    events_seen = 0

    def finished() -> bool:
        nonlocal last_report, events_seen
        for event in monitor.new_events(events_seen):
            print(f"  {event}", file=info, flush=True)
            events_seen += 1
        if time.monotonic() - last_report > 5.0 and monitor.progress is not None:
            last_report = time.monotonic()
            p = monitor.progress
            blocked = f": {p.blocked_by}" if p.blocked_by else ""
            print(f"  task {p.l_o}/{p.n_tasks} ({p.task_id}){blocked}", file=info, flush=True)
        return monitor.done or monitor.stopped is not None or stop.is_set()

    try:
        ok = supervisor.run_until(finished, timeout_s=args.timeout)
    finally:
        summary = monitor.summary()
        monitor.close()
        supervisor.stop()
    summary["supervisor_reports"] = supervisor.reports
    summary["interrupted"] = stop.is_set()
    summary["backends"] = profile_backends(profile)
    summary["recordings"] = [str(path) for path in recording_files(profile, supervisor.run_id)]
    success = ok and summary["finished"] and supervisor.failure is None
    if args.json:
        if print_json:
            print(json.dumps(summary, indent=2))
    else:
        for line in format_summary(summary):
            print(line)
        for line in supervisor.reports:
            print(f"  supervisor: {line}")
        for path in summary["recordings"]:
            print(f"  recording: {path} (htmpc-stack info {path}; Foxglove: open local file)")
    return (0 if success else 1), summary


def cmd_bench(args: argparse.Namespace) -> int:
    from htmpc_stack.bench import format_report, run_bench

    stop = threading.Event()
    _install_stop_handler(stop)
    if args.hosts:
        return _bench_hosts(args, stop)
    profile = None
    if args.profile is not None:
        profile = load_profile(args.profile)
        profile.check_host(args.host)
    # One run per rate and, with --record, each without and then with the recorder, one after the other.
    runs = [(rate, record) for rate in args.control_rate for record in ((False, True) if args.record else (False,))]
    results: dict[str, Any] = {}
    try:
        for rate, record in runs:
            name = f"{rate:g} Hz" + (", with recorder" if record else ", without recorder" if args.record else "")
            log_dir = Path(args.log_dir)
            if len(runs) > 1:
                log_dir = log_dir / name.replace(" ", "-").replace(",", "")
            results[name] = run_bench(args.duration, rate, log_dir, args.startup_timeout, stop, record=record,
                                      profile=profile, host=args.host)
            if stop.is_set():
                break
    except StartupInterrupted:
        raise  # main() reports it with the signal's exit status
    except RuntimeError as exc:
        print(f"htmpc-stack bench: {exc}", file=sys.stderr)
        return 1
    if len(runs) == 1:
        (result,) = results.values()
        print(json.dumps(result, indent=2) if args.json else format_report(result))
        return 0  # a measurement: missing a target is reported, not an error
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    for name, result in results.items():
        print(f"=== {name} ===")
        print(format_report(result))
        for path in result.get("recordings", ()):
            print(f"  recording: {path}")
    return 0


def _bench_hosts(args: argparse.Namespace, stop: threading.Event) -> int:
    from htmpc_stack.hosts_bench import format_hosts_report, run_hosts_bench

    if args.profile is not None or args.record or len(args.control_rate) > 1:
        print("htmpc-stack bench --hosts: runs its own profiles at one control rate, without the recorder "
              "(no --profile, --record or several rates)", file=sys.stderr)
        return 2
    try:
        results = run_hosts_bench(args.duration, args.control_rate[0], Path(args.log_dir), args.startup_timeout,
                                  stop)
    except StartupInterrupted:
        raise
    except RuntimeError as exc:
        print(f"htmpc-stack bench --hosts: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(results, indent=2) if args.json else format_hosts_report(results))
    return 0


def cmd_bench_driver(args: argparse.Namespace) -> int:
    from htmpc_stack.driver_bench import format_report, run_driver_bench

    stop = threading.Event()
    _install_stop_handler(stop)
    try:
        result = run_driver_bench(args.duration, args.steps, Path(args.log_dir), args.startup_timeout, stop)
    except StartupInterrupted:
        raise  # main() reports it with the signal's exit status
    except (RuntimeError, ValueError) as exc:
        print(f"htmpc-stack bench-driver: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(result, indent=2) if args.json else format_report(result))
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from htmpc_stack.check import format_results, run_check

    profile = load_profile(args.profile)
    print(f"checking the devices of {profile.path} (logs in {args.log_dir})...", flush=True)
    results = run_check(profile, Path(args.log_dir), startup_timeout_s=args.startup_timeout, host=args.host)
    for line in format_results(results):
        print(line)
    return 0 if all(r.ok for r in results) else 1


def _matching(publisher: Any) -> bool:
    """Whether a subscriber matches ``publisher`` (zenoh 1.10 returns a MatchingStatus, its stub says bool)."""
    status = publisher.matching_status
    return bool(getattr(status, "matching", status))


def cmd_inject(args: argparse.Namespace) -> int:
    """Publish one EmulatorControl to the emulator process ``args.emulator`` of the running stack."""
    from htmpc_stack.messages import EmulatorControl

    profile = load_profile(args.profile)
    command = " ".join(args.command)
    message = EmulatorControl(stamp_ns=time.time_ns(), seq=0, command=command)  # validated before it is sent
    key = Keys(profile.robot).emulator_control(args.emulator)
    if not _send_once(profile, key, message, f"{command!r}", args.timeout, listener=f"emulator {args.emulator!r}",
                      host=getattr(args, "host", None)):
        return 1
    print(f"sent {command!r} to {args.emulator} (its log says what it did)")
    return 0


def _send(session: Any, key: str, message: Message, what: str, timeout_s: float, *, listener: str = "planner") -> bool:
    """Publish ``message`` on ``key`` once a subscriber (the ``listener``) matches; False if none did in time."""
    publisher = session.declare_publisher(key)
    try:
        deadline = time.monotonic() + timeout_s
        while not _matching(publisher):
            if time.monotonic() > deadline:
                print(f"htmpc-stack: no {listener} listens on {key} (is the stack up?); {what} not sent",
                      file=sys.stderr)
                return False
            time.sleep(0.05)
        publisher.put(message.encode())
        time.sleep(0.2)  # let the sample leave before the publisher goes
        return True
    finally:
        publisher.undeclare()


def _operator_session(profile: Profile, host: str | None) -> Any:
    """The operator's session on ``host`` (None: the one machine): a client of its router in client mode, with the
    operator's certificate when security is on. ConfigError if its router does not answer."""
    import zenoh  # noqa: PLC0415

    from htmpc_stack.zconfig import open_session  # noqa: PLC0415

    config = profile.tool_session(host)
    try:
        return open_session(config)
    except zenoh.ZError as exc:
        raise ConfigError(f"cannot reach the stack's router at {', '.join(config.connect)} (is the stack up on this "
                          f"machine?): {exc}") from exc


def _send_once(profile: Profile, key: str, message: Message, what: str, timeout_s: float, *,
               listener: str = "planner", host: str | None = None) -> bool:
    """Open an operator session on ``profile``'s stack (on ``host``), :func:`_send` ``message``, close it."""
    session = _operator_session(profile, profile.check_host(host))
    try:
        return _send(session, key, message, what, timeout_s, listener=listener)
    finally:
        session.close()


def cmd_event(args: argparse.Namespace) -> int:
    """Publish one PlanEvent (``htmpc-stack event "ball taken"``)."""
    profile = load_profile(args.profile)
    message = PlanEvent(stamp_ns=time.time_ns(), seq=0, name=" ".join(args.name))
    if not _send_once(profile, Keys(profile.robot).plan_event, message, f"event {message.name!r}", args.timeout,
                      host=getattr(args, "host", None)):
        return 1
    print(f"sent event {message.name!r} (the planner's log says whether a task awaited it)")
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    """Publish one PlanCommand: pause, resume or abort the running plan."""
    profile = load_profile(args.profile)
    message = PlanCommand(stamp_ns=time.time_ns(), seq=0, command=args.action)
    if not _send_once(profile, Keys(profile.robot).plan_command, message, f"plan {args.action}", args.timeout,
                      host=getattr(args, "host", None)):
        return 1
    print(f"sent plan {args.action}")
    return 0


def cmd_certs(args: argparse.Namespace) -> int:
    """``htmpc-stack certs``: a CA and one certificate per role (and per host's router) into ``--out``."""
    from htmpc_stack.security.certs import make_certs, parse_host  # noqa: PLC0415  (cryptography, only here)

    routers = dict(parse_host(text) for text in args.host)
    issued = make_certs(args.out, routers, days=args.days, reuse_ca=args.reuse_ca, overwrite=args.force)
    print(f"CA: {issued.ca} (its key {issued.ca_key} stays here: never copy it to a host)")
    for cn, (cert, key) in issued.certs.items():
        print(f"  {cn:<20} {cert}  {key} (0600)")
    print("copy ca.pem and each host's role certificates and keys to it (docs/SECURITY.md); nothing here is "
          "committed")
    return 0


def say_live(args: argparse.Namespace, out: Any = None) -> int:
    """``htmpc-stack say TEXT``: send the instruction to the running stack's planner, print its announcement,
    follow its progress until done (0) or refused, stopped, timed out (1); Ctrl-C aborts the plan (130)."""
    import secrets

    out = out or sys.stdout
    profile = load_profile(args.profile)
    keys = Keys(profile.robot)
    text = args.instruction
    plan_id = f"p{secrets.token_hex(6)}"
    instruction = Instruction(stamp_ns=time.time_ns(), seq=0, plan_id=plan_id, text=text,
                              backend=args.backend or "grammar", architecture=args.arch or "ht")
    lock = threading.Lock()
    got: dict[str, Any] = {"announcement": None, "progress": None}

    def on_announcement(sample: Any) -> None:
        try:
            msg = decode(bytes(sample.payload), PlanAnnouncement)
        except MessageError:
            return
        if msg.plan_id == plan_id:
            with lock:
                got["announcement"] = msg

    def on_progress(sample: Any) -> None:
        try:
            msg = decode(bytes(sample.payload), PlanProgress)
        except MessageError:
            return
        if msg.plan_id == plan_id:
            with lock:
                got["progress"] = msg

    stop = StopFlag().install()
    session = _operator_session(profile, profile.check_host(getattr(args, "host", None)))
    subs = [session.declare_subscriber(keys.plan_announcement, on_announcement),
            session.declare_subscriber(keys.plan_progress, on_progress)]
    timeout_s = float(getattr(args, "timeout", 600.0))
    try:
        if not _send(session, keys.plan_instruction, instruction, "the instruction", min(timeout_s, 30.0)):
            return 1
        deadline = time.monotonic() + timeout_s
        announcement: PlanAnnouncement | None = None
        while announcement is None:
            with lock:
                announcement = got["announcement"]
            if stop.is_set() or time.monotonic() > deadline:
                print("htmpc-stack say: no answer from the planner", file=sys.stderr)
                return 130 if stop.is_set() else 1
            time.sleep(0.02)
        if announcement.accepted != "accepted":
            print(f"refused: {announcement.error}", file=out, flush=True)
            return 1
        print(f"accepted ({plan_id}): {text}", file=out)
        print("plan:", file=out)
        for line in announcement.plan:
            print(f"  {line}", file=out)
        print("tasks:", file=out)
        for line in announcement.tasks:
            print(f"  {line}", file=out)
        out.flush()
        shown: tuple[Any, ...] = ()
        while True:
            if stop.is_set():
                abort = PlanCommand(stamp_ns=time.time_ns(), seq=0, command="abort", plan_id=plan_id)
                _send(session, keys.plan_command, abort, "abort", 5.0)
                print("interrupted: sent plan abort", file=out, flush=True)
                return 130
            with lock:
                p: PlanProgress | None = got["progress"]
            if p is not None:
                now = (p.l_o, p.phase, p.waiting_for)
                if now != shown:
                    shown = now
                    waiting = f", waiting for event {p.waiting_for!r}" if p.waiting_for else ""
                    task = p.task_id or "-"
                    print(f"  [{p.elapsed_s:7.1f} s] {p.phase}: task {min(p.l_o + 1, p.n_tasks)}/{p.n_tasks} "
                          f"{task}{waiting}", file=out, flush=True)
                if p.phase == "done":
                    print(f"done: {p.n_tasks} tasks in {p.elapsed_s:.1f} s", file=out, flush=True)
                    return 0
                if p.phase == "stopped":
                    print(f"stopped: {p.stopped}", file=out, flush=True)
                    return 1
            if time.monotonic() > deadline:
                print(f"htmpc-stack say: not done within {timeout_s:g} s", file=sys.stderr)
                return 1
            time.sleep(0.05)
    finally:
        for sub in subs:
            sub.undeclare()
        session.close()


def cmd_replay(args: argparse.Namespace) -> int:
    from recordings.replay_cli import run_replay_command  # noqa: PLC0415  (keep --help fast)

    return run_replay_command(args)


def cmd_compare(args: argparse.Namespace) -> int:
    from recordings.replay_cli import run_compare_command  # noqa: PLC0415

    return run_compare_command(args)


def cmd_plot(args: argparse.Namespace) -> int:
    from recordings.replay_cli import run_plot_command  # noqa: PLC0415

    return run_plot_command(args)


def cmd_info(args: argparse.Namespace) -> int:
    from recordings.errors import RecordingError
    from recordings.reader import describe, read_recording

    try:
        recording = read_recording(args.file)
    except RecordingError as exc:
        print(f"htmpc-stack info: {exc}", file=sys.stderr)
        partial = exc.partial
        if partial is not None:
            for line in describe(partial):  # type: ignore[arg-type]
                print(line)
        return 1
    for line in describe(recording):
        print(line)
    return 0


def cmd_say(args: argparse.Namespace) -> int:
    """``say``: the dry run (planner.language.cli) or, without --dry-run, the live path (:func:`say_live`)."""
    # The planner is imported here only, when `say` runs (pyproject: the one import htmpc_stack makes of it).
    from planner.language.cli import add_say_arguments, say_dry_run  # noqa: PLC0415

    parser = argparse.ArgumentParser(
        prog="htmpc-stack say",
        description="plan a verbal instruction: --dry-run prints the plan and the task sequence and starts nothing; "
                    "without it the instruction goes to the running stack's planner (its scene and its LLM settings "
                    "apply), which announces the plan and runs it; say follows it until done (exit 0), refused or "
                    "stopped (1); Ctrl-C aborts the plan")
    add_say_arguments(parser)
    parser.add_argument("--profile", type=profile_path, default=str(DEFAULT_PROFILE),
                        help=f"the running stack's profile (live path; {DEFAULT_PROFILE.stem})")
    parser.add_argument("--timeout", type=SECONDS, default=600.0,
                        help="give up if the plan is not done within this many seconds (live path; 600)")
    add_host_argument(parser)
    say = parser.parse_args(args.say_args)
    if say.dry_run:
        return say_dry_run(say.instruction, say.scene, say.backend, say.arch, llm_url=say.llm_url,
                           llm_model=say.llm_model, llm_timeout=say.llm_timeout)
    return say_live(say)


def _count(text: str) -> int:
    """An argparse type: a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} is not a whole number >= 1")
    return value


def _number(low: float, *, inclusive: bool, unit: str):
    """An argparse type: a finite float above ``low`` (or equal to it if ``inclusive``)."""
    bound = f">= {low:g}" if inclusive else f"> {low:g}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(value) or value < low or (value == low and not inclusive):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number {bound} {unit}".rstrip())
        return value

    return parse


def _numbers(low: float, *, unit: str):
    """An argparse type: comma-separated finite floats above ``low``."""
    one = _number(low, inclusive=False, unit=unit)

    def parse(text: str) -> tuple[float, ...]:
        values = tuple(one(part.strip()) for part in text.split(","))
        if len(set(values)) != len(values):
            raise argparse.ArgumentTypeError(f"{text!r} lists a value twice")
        return values

    return parse


SECONDS = _number(0.0, inclusive=False, unit="[s]")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="htmpc-stack", description="Run the HTMPC stack's processes from a profile.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, func, help_text in (
        ("up", cmd_up, "start every process group in order and run until Ctrl-C"),
        ("demo", cmd_demo, "run the delivery mission headless end to end and print a summary (exit 0 on success)"),
    ):
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--profile", type=profile_path, default=str(DEFAULT_PROFILE),
                       help=f"profile YAML, or a name in profiles/ ({DEFAULT_PROFILE.stem})")
        p.add_argument("--log-dir", default="results/stack-logs", help="per-process logs (results/stack-logs)")
        p.add_argument("--startup-timeout", type=SECONDS, default=180.0,
                       help="seconds each group may take to come alive (180; the first run compiles)")
        p.add_argument("--no-record", action="store_true",
                       help=f"run without the MCAP recorder (default: record into ${RECORD_DIR_ENV} or "
                            f"{DEFAULT_RECORD_DIR})")
        add_host_argument(p)
        p.set_defaults(func=func)
        if name == "demo":
            p.add_argument("--timeout", type=SECONDS, default=600.0, help="mission time limit [s] (600)")
            p.add_argument("--json", action="store_true", help="print the summary as JSON")
            p.add_argument("--say", metavar="INSTRUCTION", default=None,
                           help="run this instruction (planned in the planner's scene) instead of the mission file")
            p.add_argument("--backend", choices=("grammar", "llm", "checked"), default="grammar",
                           help="--say: the language backend (grammar; checked: the grammar and the LLM, a "
                                "disagreement refused)")
            p.add_argument("--arch", choices=("ht", "st", "both"), default="ht",
                           help="--say: the task architecture (ht); both: the instruction (default "
                                f"{DELIVERY_INSTRUCTION!r}) with HT-Arch, then ST-Arch, each in a fresh stack, "
                                "and the ratio of their mission times beside the paper's")
    bench_help = "measure state-to-command latency, overhead beyond the solve and deadline misses (sim stack)"
    p = sub.add_parser("bench", help=bench_help, description=bench_help)
    p.add_argument("--duration", type=SECONDS, default=120.0, help="measurement time once the controller solves [s]")
    p.add_argument("--control-rate", type=_numbers(0.0, unit="[Hz]"), default=(50.0,), metavar="HZ[,HZ...]",
                   help="HTMPC control_rate_hz [Hz], or several, one run each (50; e.g. 50,100)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--record", action="store_true",
                   help="run the bench twice, without and then with the MCAP recorder, and report both "
                        "(deadline misses with and without recording)")
    p.add_argument("--log-dir", default="results/bench-logs", help="per-process logs (results/bench-logs)")
    p.add_argument("--startup-timeout", type=SECONDS, default=180.0,
                   help="seconds each group may take to come alive (180; the first run compiles)")
    p.add_argument("--hosts", action="store_true",
                   help="one host and two hosts (network namespaces: needs root), open and with TLS and access "
                        "control, one run each (docs/DEPLOYMENT.md); --duration is per run")
    p.add_argument("--profile", type=profile_path, default=None,
                   help="measure on this profile (its controller and planner get the bench's settings) instead of "
                        "sim; with several hosts, --host is the one that runs the controller")
    add_host_argument(p)
    p.set_defaults(func=cmd_bench)
    info_help = "describe an MCAP recording: channels, counts, time range, metadata, whether it is truncated"
    p = sub.add_parser("info", help=info_help, description=info_help)
    p.add_argument("file", help="an .mcap file")
    p.set_defaults(func=cmd_info)
    driver_help = ("measure the UR10 driver's rtde backend (through the UR emulator) beside its sim backend: "
                   "command -> joint motion and reading -> bus latency; then the Ridgeback's CAN frames/s and bus "
                   "load against a streaming and a polling firmware, beside Clearpath's own driver's")
    p = sub.add_parser("bench-driver", help=driver_help, description=driver_help)
    p.add_argument("--duration", type=SECONDS, default=30.0, help="measurement time per backend [s] (30)")
    p.add_argument("--steps", type=_count, default=None,
                   help="speed steps per backend, spread over --duration (default: one per second)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--log-dir", default="results/bench-driver-logs",
                   help="per-process logs, one folder per backend (results/bench-driver-logs)")
    p.add_argument("--startup-timeout", type=SECONDS, default=60.0,
                   help="seconds each group may take to come alive (60)")
    p.set_defaults(func=cmd_bench_driver)
    check_help = "connect to every configured device and print what it found, moving nothing (exit 1 if one is missing)"
    p = sub.add_parser("check", help=check_help, description=check_help)
    p.add_argument("--profile", type=profile_path, required=True, help="profile YAML, or a name in profiles/")
    p.add_argument("--log-dir", default="results/check-logs", help="logs of what it starts (results/check-logs)")
    p.add_argument("--startup-timeout", type=SECONDS, default=120.0,
                   help="seconds each group before the devices may take to come alive (120)")
    add_host_argument(p)
    p.set_defaults(func=cmd_check)
    inject_help = "inject a fault into a running hardware emulator (e.g. ur_emulator protective-stop)"
    p = sub.add_parser("inject", help=inject_help, description=inject_help)
    p.add_argument("--profile", type=profile_path, required=True, help="the running stack's profile")
    p.add_argument("--timeout", type=SECONDS, default=10.0, help="wait this long for the emulator [s] (10)")
    p.add_argument("emulator", help="the emulator's process name in the profile (ur_emulator, ridgeback_emulator)")
    p.add_argument("command", nargs="+", help="the fault in words; each emulator lists what it understands")
    add_host_argument(p)
    p.set_defaults(func=cmd_inject)
    event_help = "send a named event to the running planner (ends a task held until it, e.g. \"ball taken\")"
    p = sub.add_parser("event", help=event_help, description=event_help)
    p.add_argument("name", nargs="+", help="the event, in words")
    p.add_argument("--profile", type=profile_path, required=True, help="the running stack's profile")
    p.add_argument("--timeout", type=SECONDS, default=10.0, help="wait this long for the planner [s] (10)")
    add_host_argument(p)
    p.set_defaults(func=cmd_event)
    plan_help = "pause (the robot brakes), resume (from where it stands) or abort the running plan"
    p = sub.add_parser("plan", help=plan_help, description=plan_help)
    p.add_argument("action", choices=PLAN_COMMANDS)
    p.add_argument("--profile", type=profile_path, required=True, help="the running stack's profile")
    p.add_argument("--timeout", type=SECONDS, default=10.0, help="wait this long for the planner [s] (10)")
    add_host_argument(p)
    p.set_defaults(func=cmd_plan)
    certs_help = ("make a CA and one certificate per role (driver, controller, planner, operator, recorder, mocap, "
                  "plant, router) and per host's router, for TLS with mutual authentication and access control")
    p = sub.add_parser("certs", help=certs_help, description=certs_help)
    p.add_argument("--out", default="certs", help="output folder (certs/, ignored by git); keys are written 0600")
    p.add_argument("--host", action="append", default=[], metavar="NAME[=ADDR,...]",
                   help="a host's router: its certificate router-NAME carries these names and addresses "
                        "(and localhost, 127.0.0.1; a bare NAME: a router on loopback only); repeat per host")
    p.add_argument("--days", type=_count, default=365, help="validity of the role and router certificates (365)")
    p.add_argument("--reuse-ca", action="store_true",
                   help="sign with the ca.pem/ca.key already in --out (a rotation of the role certificates)")
    p.add_argument("--force", action="store_true", help="replace existing certificates and keys")
    p.set_defaults(func=cmd_certs)
    say_help = "plan a verbal instruction (--dry-run: print the plan and the task sequence); say --help for more"
    # Its options are planner.language.cli.add_say_arguments, parsed when it runs (no prefix: every word is its).
    p = sub.add_parser("say", help=say_help, description=say_help, add_help=False, prefix_chars="\0")
    p.add_argument("say_args", nargs="*", help="the instruction and the options of say")
    p.set_defaults(func=cmd_say)
    p = sub.add_parser("settings", help="print every node's settings (name, type, unit, default, bounds, doc)")
    p.add_argument("node", nargs="?", help="a node's module, as in a profile (default: every node)")
    p.add_argument("--markdown", action="store_true", help="print docs/SETTINGS.md")
    p.set_defaults(func=cmd_settings)
    from recordings.replay_cli import add_recording_commands  # noqa: PLC0415  (argument definitions only)

    add_recording_commands(sub, replay=cmd_replay, compare=cmd_compare, plot=cmd_plot)
    return parser


def cmd_settings(args: argparse.Namespace) -> int:
    from stack_cli.settings import run  # noqa: PLC0415  (the command's module, above the plumbing; issue 23's CLI)

    return run(args)


def _show_progress() -> None:
    """Print the supervisor's start-up progress (groups, the controller's first build) on stderr."""
    progress = logging.getLogger(PROGRESS_LOGGER)
    if not progress.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(message)s"))
        progress.addHandler(handler)
    progress.setLevel(logging.INFO)
    progress.propagate = False


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    _show_progress()
    try:
        return args.func(args)
    except StartupInterrupted as exc:
        print(f"htmpc-stack: {exc}", file=sys.stderr)
        return 128 + exc.signum
    except (ConfigError, StartupError) as exc:  # ConfigError: a profile (ProfileError), a setting, a session
        print(f"htmpc-stack: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
