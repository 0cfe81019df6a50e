"""``htmpc-stack``: run the distributed stack from a profile.

    htmpc-stack up   --profile profiles/sim.yaml    start every group, run until Ctrl-C
    htmpc-stack demo [--profile profiles/sim.yaml]  the delivery mission end to end, then a summary
    htmpc-stack bench [--duration 120] [--control-rate 50] [--json]
                                                    state-to-command latency, overhead, deadline misses
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
import time
from pathlib import Path

from htmpc_stack.keys import Keys
from htmpc_stack.messages import ControllerStatus, MessageError, NodeStatus, PlanProgress, decode
from htmpc_stack.profile import load_profile
from htmpc_stack.supervisor import StartupError, Supervisor
from mm_description.errors import ConfigError

DEFAULT_PROFILE = Path(__file__).resolve().parent.parent / "profiles" / "sim.yaml"
log = logging.getLogger("htmpc-stack")


class MissionMonitor:
    """Follows plan/progress, ctrl/status and node status during a mission (supervisor's session)."""

    def __init__(self, supervisor: Supervisor) -> None:
        keys = Keys(supervisor.profile.robot)
        self.progress: PlanProgress | None = None
        self.started_at: float | None = None
        self.finished_at: float | None = None
        self.task_errors: dict[str, float] = {}
        self.controller: ControllerStatus | None = None
        self.nodes: dict[str, NodeStatus] = {}
        self.rejected = 0
        self._lock = threading.Lock()
        session = supervisor.session
        self._subs = [
            session.declare_subscriber(keys.plan_progress, self._on(PlanProgress, self._progress)),
            session.declare_subscriber(keys.ctrl_status, self._on(ControllerStatus, self._status)),
            session.declare_subscriber(keys.all_status, self._on(NodeStatus, self._node)),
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
        self.progress = msg
        if msg.done and self.finished_at is None:
            self.finished_at = time.monotonic()

    def _status(self, msg: ControllerStatus) -> None:
        self.controller = msg
        for task_id, err in zip(msg.window_ids, msg.task_errors_m, strict=False):
            self.task_errors[task_id] = err  # the last error seen while the task was in the window

    def _node(self, msg: NodeStatus) -> None:
        self.nodes[msg.node] = msg

    @property
    def done(self) -> bool:
        return self.progress is not None and self.progress.done

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()

    def summary(self) -> dict:
        with self._lock:
            wall = None
            if self.started_at is not None:
                wall = (self.finished_at or time.monotonic()) - self.started_at
            ctrl = self.controller
            return {
                "finished": self.done,
                "tasks_done": self.progress.l_o if self.progress else 0,
                "tasks_total": self.progress.n_tasks if self.progress else None,
                # The planner's own account, on the stack clock: simulated time in lockstep.
                "mission_time_s": self.progress.elapsed_s if self.progress else None,
                "wall_time_s": wall,
                "task_errors_m": dict(self.task_errors),
                "controller": None if ctrl is None else {
                    "fallbacks": ctrl.fallback_count, "last_fallback": ctrl.last_fallback,
                    "deadline_misses": ctrl.deadline_misses, "last_solve_ms": ctrl.solve_time_ms,
                },
                "node_deadline_misses": {n: s.deadline_misses for n, s in sorted(self.nodes.items())},
                "node_dropped_messages": {n: s.dropped_messages for n, s in sorted(self.nodes.items())},
            }


def _install_stop_handler(stop: threading.Event) -> None:
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())


def cmd_up(args: argparse.Namespace) -> int:
    profile = load_profile(args.profile)
    supervisor = Supervisor(profile, Path(args.log_dir), startup_timeout_s=args.startup_timeout)
    stop = threading.Event()
    _install_stop_handler(stop)
    supervisor.start()
    print(f"stack up ({', '.join(supervisor.processes)}); logs in {args.log_dir}; Ctrl-C stops it", flush=True)
    try:
        supervisor.run_until(stop.is_set)
    finally:
        print("stopping (reverse order)...", flush=True)
        supervisor.stop()
    if supervisor.failure:
        print(f"htmpc-stack: {supervisor.failure}", file=sys.stderr)
        return 1
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    profile = load_profile(args.profile)
    supervisor = Supervisor(profile, Path(args.log_dir), startup_timeout_s=args.startup_timeout)
    stop = threading.Event()
    _install_stop_handler(stop)
    print(f"starting the stack from {profile.path} (logs in {args.log_dir})...", flush=True)
    supervisor.start()
    monitor = MissionMonitor(supervisor)
    print("stack up; running the delivery mission", flush=True)
    last_report = 0.0

    def finished() -> bool:
        nonlocal last_report
        if time.monotonic() - last_report > 5.0 and monitor.progress is not None:
            last_report = time.monotonic()
            p = monitor.progress
            print(f"  task {p.l_o}/{p.n_tasks} ({p.task_id})", flush=True)
        return monitor.done or stop.is_set()

    try:
        ok = supervisor.run_until(finished, timeout_s=args.timeout)
    finally:
        summary = monitor.summary()
        monitor.close()
        supervisor.stop()
    summary["supervisor_reports"] = supervisor.reports
    success = ok and summary["finished"] and supervisor.failure is None
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"mission {'completed' if summary['finished'] else 'NOT completed'}: "
              f"{summary['tasks_done']}/{summary['tasks_total']} tasks in "
              f"{summary['mission_time_s'] or 0.0:.1f} s of stack time ({summary['wall_time_s'] or 0.0:.1f} s wall)")
        for task_id, err in summary["task_errors_m"].items():
            print(f"  {task_id:<24} last error {1e3 * err:8.1f} mm")
        ctrl = summary["controller"] or {}
        print(f"  controller: {ctrl.get('fallbacks')} fallbacks, {ctrl.get('deadline_misses')} deadline misses")
        print(f"  deadline misses per node: {summary['node_deadline_misses']}")
        for line in supervisor.reports:
            print(f"  supervisor: {line}")
    return 0 if success else 1


def cmd_bench(args: argparse.Namespace) -> int:
    from htmpc_stack.bench import format_report, run_bench

    stop = threading.Event()
    _install_stop_handler(stop)
    try:
        result = run_bench(args.duration, args.control_rate, Path(args.log_dir), args.startup_timeout, stop)
    except RuntimeError as exc:
        print(f"htmpc-stack bench: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(result, indent=2) if args.json else format_report(result))
    return 0  # a measurement: missing a target is reported, not an error


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="htmpc-stack", description="Run the HTMPC stack's processes from a profile.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, func, help_text in (
        ("up", cmd_up, "start every process group in order and run until Ctrl-C"),
        ("demo", cmd_demo, "run the delivery mission headless end to end and print a summary (exit 0 on success)"),
    ):
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--profile", default=str(DEFAULT_PROFILE), help=f"profile YAML ({DEFAULT_PROFILE.name})")
        p.add_argument("--log-dir", default="results/stack-logs", help="per-process logs (results/stack-logs)")
        p.add_argument("--startup-timeout", type=float, default=180.0,
                       help="seconds each group may take to come alive (180; the first run compiles)")
        p.set_defaults(func=func)
        if name == "demo":
            p.add_argument("--timeout", type=float, default=600.0, help="mission time limit [s] (600)")
            p.add_argument("--json", action="store_true", help="print the summary as JSON")
    bench_help = "measure state-to-command latency, overhead beyond the solve and deadline misses (sim stack)"
    p = sub.add_parser("bench", help=bench_help, description=bench_help)
    p.add_argument("--duration", type=float, default=120.0, help="measurement time once the controller solves [s]")
    p.add_argument("--control-rate", type=float, default=50.0, help="HTMPC control_rate_hz [Hz] (50)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--log-dir", default="results/bench-logs", help="per-process logs (results/bench-logs)")
    p.add_argument("--startup-timeout", type=float, default=180.0,
                   help="seconds each group may take to come alive (180; the first run compiles)")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except (ConfigError, StartupError) as exc:  # ConfigError: a profile (ProfileError), a setting, a session
        print(f"htmpc-stack: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
