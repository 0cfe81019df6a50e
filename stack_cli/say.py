"""``say``: plan a verbal instruction (``--dry-run``), or send it to the running stack's planner and follow it."""

from __future__ import annotations

import argparse
import secrets
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any, TextIO

from htmpc_stack.keys import Keys
from htmpc_stack.messages import Instruction, MessageError, PlanAnnouncement, PlanCommand, PlanProgress, decode
from htmpc_stack.profile import load_profile
from stack_cli.bus import operator_session, send
from stack_cli.command import Command
from stack_cli.common import DEFAULT_PROFILE, add_host_argument, profile_path
from stack_cli.stop import StopFlag
from stackbase.argtypes import SECONDS

EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT): the plan was aborted."""
SEND_TIMEOUT_S = 30.0
"""At most this long for the planner to listen before the instruction is given up [s]."""
ABORT_TIMEOUT_S = 5.0
POLL_S = 0.05
HELP = "plan a verbal instruction (--dry-run: print the plan and the task sequence); say --help for more"
DESCRIPTION = ("plan a verbal instruction: --dry-run prints the plan and the task sequence and starts nothing; without "
               "it the instruction goes to the running stack's planner (its scene and its LLM settings apply), which "
               "announces the plan and runs it; say follows it until done (exit 0), refused or stopped (1); Ctrl-C "
               "aborts the plan")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The planner's options of an instruction (planner.language.cli), then those of the live path."""
    from planner.language.cli import add_say_arguments  # noqa: PLC0415  (the planner: only when say is used)

    add_say_arguments(parser)
    parser.add_argument("--profile", type=profile_path, default=str(DEFAULT_PROFILE),
                        help=f"the running stack's profile (live path; {DEFAULT_PROFILE.stem})")
    parser.add_argument("--timeout", type=SECONDS, default=600.0,
                        help="give up if the plan is not done within this many seconds (live path; 600)")
    add_host_argument(parser)


def cmd_say(args: argparse.Namespace) -> int:
    """``say``: the dry run (planner.language.cli) or, without --dry-run, the live path (:func:`say_live`)."""
    if args.dry_run:
        from planner.language.cli import say_dry_run  # noqa: PLC0415

        return say_dry_run(args.instruction, args.scene, args.backend, args.arch, llm_url=args.llm_url,
                           llm_model=args.llm_model, llm_timeout=args.llm_timeout)
    return say_live(args)


@dataclass
class _Heard:
    """The planner's answers to one plan, as its subscribers receive them (under :attr:`lock`)."""

    plan_id: str
    announcement: PlanAnnouncement | None = None
    progress: PlanProgress | None = None
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on(self, cls: type, attribute: str) -> Any:
        def callback(sample: Any) -> None:
            try:
                msg: Any = decode(bytes(sample.payload), cls)
            except MessageError:
                return
            if msg.plan_id == self.plan_id:
                with self.lock:
                    setattr(self, attribute, msg)
        return callback

    def last(self, attribute: str) -> Any:
        with self.lock:
            return getattr(self, attribute)


def say_live(args: argparse.Namespace, out: TextIO | None = None) -> int:
    """``htmpc-stack say TEXT``: send the instruction to the running stack's planner, print its announcement,
    follow its progress until done (0) or refused, stopped, timed out (1); Ctrl-C aborts the plan (130)."""
    out = out or sys.stdout
    profile = load_profile(args.profile)
    keys = Keys(profile.robot)
    heard = _Heard(plan_id=f"p{secrets.token_hex(6)}")
    instruction = Instruction(stamp_ns=time.time_ns(), seq=0, plan_id=heard.plan_id, text=args.instruction,
                              backend=args.backend or "grammar", architecture=args.arch or "ht")
    stop = StopFlag().install()
    session = operator_session(profile, profile.check_host(getattr(args, "host", None)))
    subs = [session.declare_subscriber(keys.plan_announcement, heard.on(PlanAnnouncement, "announcement")),
            session.declare_subscriber(keys.plan_progress, heard.on(PlanProgress, "progress"))]
    timeout_s = float(getattr(args, "timeout", 600.0))
    try:
        if not send(session, keys.plan_instruction, instruction, "the instruction", min(timeout_s, SEND_TIMEOUT_S)):
            return 1
        deadline = time.monotonic() + timeout_s
        code = _announced(heard, stop, deadline, args.instruction, out)
        if code is not None:
            return code
        return _follow(session, keys, heard, stop, deadline, timeout_s, out)
    finally:
        for sub in subs:
            sub.undeclare()
        session.close()


def _announced(heard: _Heard, stop: StopFlag, deadline: float, text: str, out: TextIO) -> int | None:
    """Wait for the planner's announcement and print it: None if it accepted the plan, else the exit status."""
    announcement: PlanAnnouncement | None = None
    while announcement is None:
        announcement = heard.last("announcement")
        if stop.is_set() or time.monotonic() > deadline:
            print("htmpc-stack say: no answer from the planner", file=sys.stderr)
            return EXIT_INTERRUPTED if stop.is_set() else 1
        time.sleep(0.02)
    if announcement.accepted != "accepted":
        print(f"refused: {announcement.error}", file=out, flush=True)
        return 1
    print(f"accepted ({heard.plan_id}): {text}", file=out)
    print("plan:", file=out)
    for line in announcement.plan:
        print(f"  {line}", file=out)
    print("tasks:", file=out)
    for line in announcement.tasks:
        print(f"  {line}", file=out)
    out.flush()
    return None


def _follow(session: Any, keys: Keys, heard: _Heard, stop: StopFlag, deadline: float, timeout_s: float,
            out: TextIO) -> int:
    """Print the plan's progress as it changes until it is done (0), stopped or late (1), or Ctrl-C (abort, 130)."""
    shown: tuple[Any, ...] = ()
    while True:
        if stop.is_set():
            abort = PlanCommand(stamp_ns=time.time_ns(), seq=0, command="abort", plan_id=heard.plan_id)
            send(session, keys.plan_command, abort, "abort", ABORT_TIMEOUT_S)
            print("interrupted: sent plan abort", file=out, flush=True)
            return EXIT_INTERRUPTED
        p: PlanProgress | None = heard.last("progress")
        if p is not None:
            now = (p.l_o, p.phase, p.waiting_for)
            if now != shown:
                shown = now
                waiting = f", waiting for event {p.waiting_for!r}" if p.waiting_for else ""
                print(f"  [{p.elapsed_s:7.1f} s] {p.phase}: task {min(p.l_o + 1, p.n_tasks)}/{p.n_tasks} "
                      f"{p.task_id or '-'}{waiting}", file=out, flush=True)
            if p.phase == "done":
                print(f"done: {p.n_tasks} tasks in {p.elapsed_s:.1f} s", file=out, flush=True)
                return 0
            if p.phase == "stopped":
                print(f"stopped: {p.stopped}", file=out, flush=True)
                return 1
        if time.monotonic() > deadline:
            print(f"htmpc-stack say: not done within {timeout_s:g} s", file=sys.stderr)
            return 1
        time.sleep(POLL_S)


SAY = Command("say", HELP, add_arguments, cmd_say, description=DESCRIPTION)
