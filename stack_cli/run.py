"""``up`` (the stack until Ctrl-C) and ``demo`` (a mission end to end, then its summary)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from htmpc_stack.profile import Profile, derive_profile, load_profile
from htmpc_stack.profile_recorder import recording_files, recording_profile
from htmpc_stack.supervisor import Supervisor
from stack_cli.command import Command
from stack_cli.common import REPO, add_stack_arguments, share
from stack_cli.monitor import MissionMonitor, MissionSummary
from stack_cli.report import architecture_comparison, format_comparison, format_summary
from stack_cli.stop import StopFlag
from stackbase.argtypes import SECONDS
from stackbase.errors import ConfigError

SAY_PROFILE = "demo-say-profile.yaml"
"""The profile ``demo --say`` runs: the user's, with the planner's ``instruction`` set, in the log folder."""
DELIVERY_INSTRUCTION = "deliver to Red, Blue, then Yellow"
"""What ``demo --arch both`` runs when no ``--say`` is given: one round of the paper's delivery."""
NOT_RUN = {"finished": False, "mission_time_s": None}
"""``demo --arch both --json``'s account of a mission that did not run (not plannable, or after Ctrl-C)."""
PROGRESS_PERIOD_S = 5.0
"""How often the demo says which task the mission is at [s]."""


def cmd_up(args: argparse.Namespace) -> int:
    profile = recording_profile(load_profile(args.profile), record=not args.no_record)
    supervisor = Supervisor(profile, Path(args.log_dir), startup_timeout_s=args.startup_timeout, host=args.host)
    stop = StopFlag().install()
    print(f"starting {share(supervisor)} from {profile.path} (logs in {args.log_dir}, run {supervisor.run_id})...",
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


def add_demo_arguments(parser: argparse.ArgumentParser) -> None:
    add_stack_arguments(parser)
    parser.add_argument("--timeout", type=SECONDS, default=600.0, help="mission time limit [s] (600)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--say", metavar="INSTRUCTION", default=None,
                        help="run this instruction (planned in the planner's scene) instead of the mission file")
    parser.add_argument("--backend", choices=("grammar", "llm", "checked"), default="grammar",
                        help="--say: the language backend (grammar; checked: the grammar and the LLM, a "
                             "disagreement refused)")
    parser.add_argument("--arch", choices=("ht", "st", "both"), default="ht",
                        help="--say: the task architecture (ht); both: the instruction (default "
                             f"{DELIVERY_INSTRUCTION!r}) with HT-Arch, then ST-Arch, each in a fresh stack, "
                             "and the ratio of their mission times beside the paper's")


def cmd_demo(args: argparse.Namespace) -> int:
    if args.arch != "both":
        return _demo(args, args.say, args.arch, Path(args.log_dir))[0]
    say = args.say if args.say is not None else DELIVERY_INSTRUCTION
    info = sys.stderr if args.json else sys.stdout
    results: dict[str, MissionSummary | None] = {}
    codes = []
    for arch in ("ht", "st"):
        print(f"--- {arch.upper()}-Arch: {say!r}", file=info, flush=True)
        code, summary = _demo(args, say, arch, Path(args.log_dir) / arch, print_json=False)
        codes.append(code)
        results[arch] = summary
        if summary is not None and summary.interrupted:  # Ctrl-C: no second stack
            results.setdefault("st", None)
            break
    comparison = architecture_comparison(results["ht"], results["st"])
    controller = next((p for p in load_profile(args.profile).processes.values() if p.module == "htmpc.node"), None)
    comparison["controller_params"] = None if controller is None else controller.settings.get("params")
    if args.json:
        architectures = {arch: NOT_RUN if s is None else s.to_json() for arch, s in results.items()}
        print(json.dumps({"instruction": say, "architectures": architectures, "comparison": comparison}, indent=2))
    else:
        for line in format_comparison(comparison):
            print(line)
    return 0 if all(code == 0 for code in codes) else 1


def say_profile(profile: Profile, text: str, log_dir: Path, *, backend: str, architecture: str) -> Profile:
    """``profile`` with its planner planning ``text`` at start instead of running its mission file. Every process
    reads its settings from the profile file, so the copy is written to ``log_dir`` (:data:`SAY_PROFILE`)."""
    planner = next((n for n, p in profile.processes.items() if p.module == "planner.node"), None)
    if planner is None:
        raise ConfigError(f"{profile.path}: no planner process (module planner.node) to give the instruction to")
    log_dir.mkdir(parents=True, exist_ok=True)
    return derive_profile(profile.path, log_dir / SAY_PROFILE, settings={
        planner: {"instruction": text, "backend": backend, "architecture": architecture}})


def _print_say_plan(profile: Profile, text: str, backend: str, architecture: str, out: TextIO) -> int:
    """Plan ``text`` here first, in the planner's scene, and print it: an instruction that cannot be planned
    fails before anything starts (exit 1)."""
    from planner.language.cli import say_dry_run  # noqa: PLC0415  (the planner's language, only for --say)

    planner = next(p for p in profile.processes.values() if p.module == "planner.node")
    scene = str(planner.settings.get("scene", "delivery"))
    if "/" not in scene and not scene.endswith((".yaml", ".yml")):
        scene = str(REPO / "planner" / "scenes" / f"{scene}.yaml")
    stdout = sys.stdout
    sys.stdout = out
    try:
        return say_dry_run(text, scene, backend, architecture)
    finally:
        sys.stdout = stdout


def profile_backends(profile: Profile) -> dict[str, str]:
    """The ``backend`` setting of each process that has one (the drivers and the motion-capture bridge)."""
    return {name: str(profile.process(name).settings["backend"]) for group in profile.groups for name in group
            if "backend" in profile.process(name).settings}


def _demo(args: argparse.Namespace, say: str | None, arch: str, log_dir: Path,
          print_json: bool = True) -> tuple[int, MissionSummary | None]:
    """One demo run (:func:`cmd_demo`): its exit code and summary (None: the instruction could not be planned)."""
    info = sys.stderr if args.json else sys.stdout  # with --json, stdout holds the summary only
    profile = load_profile(args.profile)
    what = "the delivery mission"
    if say is not None:
        profile = say_profile(profile, say, log_dir, backend=args.backend, architecture=arch)
        if _print_say_plan(profile, say, args.backend, arch, info) != 0:
            return 1, None
        what = f"the instruction {say!r}"
    profile = recording_profile(profile, record=not args.no_record)
    supervisor = Supervisor(profile, log_dir, startup_timeout_s=args.startup_timeout, host=args.host,
                            await_all_groups=True)
    stop = StopFlag().install()
    print(f"starting {share(supervisor)} from {profile.path} (logs in {log_dir}, run {supervisor.run_id})...",
          file=info, flush=True)
    supervisor.start()
    monitor = MissionMonitor(supervisor)
    print(f"stack up; running {what}", file=info, flush=True)
    watch = _MissionWatch(monitor, stop, info)
    try:
        ok = supervisor.run_until(watch.finished, timeout_s=args.timeout)
    finally:
        summary = monitor.summary()
        monitor.close()
        supervisor.stop()
    summary.supervisor_reports = supervisor.reports
    summary.interrupted = stop.is_set()
    summary.backends = profile_backends(profile)
    summary.recordings = [str(path) for path in recording_files(profile, supervisor.run_id)]
    success = ok and summary.finished and supervisor.failure is None
    if args.json:
        if print_json:
            print(json.dumps(summary.to_json(), indent=2))
    else:
        _print_summary(summary)
    return (0 if success else 1), summary


class _MissionWatch:
    """The demo's wait: prints the monitor's new events as they come and the task every few seconds."""

    def __init__(self, monitor: MissionMonitor, stop: StopFlag, info: Any) -> None:
        self.monitor, self.stop, self.info = monitor, stop, info
        self.last_report = 0.0
        self.events_seen = 0

    def finished(self) -> bool:
        monitor, info = self.monitor, self.info
        for event in monitor.new_events(self.events_seen):
            print(f"  {event}", file=info, flush=True)
            self.events_seen += 1
        if time.monotonic() - self.last_report > PROGRESS_PERIOD_S and monitor.progress is not None:
            self.last_report = time.monotonic()
            p = monitor.progress
            blocked = f": {p.blocked_by}" if p.blocked_by else ""
            print(f"  task {p.l_o}/{p.n_tasks} ({p.task_id}){blocked}", file=info, flush=True)
        return monitor.done or monitor.stopped is not None or self.stop.is_set()


def _print_summary(summary: MissionSummary) -> None:
    for line in format_summary(summary):
        print(line)
    for line in summary.supervisor_reports:
        print(f"  supervisor: {line}")
    for path in summary.recordings:
        print(f"  recording: {path} (htmpc-stack info {path}; Foxglove: open local file)")


UP = Command("up", "start every process group in order and run until Ctrl-C", add_stack_arguments, cmd_up)
DEMO = Command("demo", "run the delivery mission headless end to end and print a summary (exit 0 on success)",
               add_demo_arguments, cmd_demo)
COMMANDS = (UP, DEMO)
