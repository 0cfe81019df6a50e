"""Messages to a running stack: ``inject`` (a fault into an emulator), ``event`` and ``plan`` (to the planner)."""

from __future__ import annotations

import argparse
import time

from htmpc_stack.keys import Keys
from htmpc_stack.messages import PLAN_COMMANDS, EmulatorControl, PlanCommand, PlanEvent
from htmpc_stack.profile import load_profile
from stack_cli.bus import send_once
from stack_cli.command import Command
from stack_cli.common import add_running_profile


def add_inject_arguments(p: argparse.ArgumentParser) -> None:
    add_running_profile(p, "emulator")
    p.add_argument("emulator", help="the emulator's process name in the profile (ur_emulator, ridgeback_emulator)")
    p.add_argument("command", nargs="+", help="the fault in words; each emulator lists what it understands")


def cmd_inject(args: argparse.Namespace) -> int:
    """Publish one EmulatorControl to the emulator process ``args.emulator`` of the running stack."""
    profile = load_profile(args.profile)
    command = " ".join(args.command)
    message = EmulatorControl(stamp_ns=time.time_ns(), seq=0, command=command)  # validated before it is sent
    key = Keys(profile.robot).emulator_control(args.emulator)
    if not send_once(profile, key, message, f"{command!r}", args.timeout, listener=f"emulator {args.emulator!r}",
                     host=getattr(args, "host", None)):
        return 1
    print(f"sent {command!r} to {args.emulator} (its log says what it did)")
    return 0


def add_event_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", nargs="+", help="the event, in words")
    add_running_profile(p, "planner")


def cmd_event(args: argparse.Namespace) -> int:
    """Publish one PlanEvent (``htmpc-stack event "ball taken"``)."""
    profile = load_profile(args.profile)
    message = PlanEvent(stamp_ns=time.time_ns(), seq=0, name=" ".join(args.name))
    if not send_once(profile, Keys(profile.robot).plan_event, message, f"event {message.name!r}", args.timeout,
                     host=getattr(args, "host", None)):
        return 1
    print(f"sent event {message.name!r} (the planner's log says whether a task awaited it)")
    return 0


def add_plan_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=PLAN_COMMANDS)
    add_running_profile(p, "planner")


def cmd_plan(args: argparse.Namespace) -> int:
    """Publish one PlanCommand: pause, resume or abort the running plan."""
    profile = load_profile(args.profile)
    message = PlanCommand(stamp_ns=time.time_ns(), seq=0, command=args.action)
    if not send_once(profile, Keys(profile.robot).plan_command, message, f"plan {args.action}", args.timeout,
                     host=getattr(args, "host", None)):
        return 1
    print(f"sent plan {args.action}")
    return 0


INJECT = Command("inject", "inject a fault into a running hardware emulator (e.g. ur_emulator protective-stop)",
                 add_inject_arguments, cmd_inject)
EVENT = Command("event", "send a named event to the running planner (ends a task held until it, e.g. \"ball taken\")",
                add_event_arguments, cmd_event)
PLAN = Command("plan", "pause (the robot brakes), resume (from where it stands) or abort the running plan",
               add_plan_arguments, cmd_plan)
