"""The operator commands ``inject``, ``event`` and ``plan``: one message to the process that listens, or a clear
error when none does."""

from __future__ import annotations

import argparse
import threading
from pathlib import Path

from helpers import free_port, wait_until

from htmpc_stack.keys import Keys
from htmpc_stack.messages import EmulatorControl, PlanCommand, PlanEvent, decode
from htmpc_stack.profile import derive_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.zconfig import loopback_endpoint, open_session, peer_config
from stack_cli.operator import cmd_event, cmd_inject, cmd_plan

REPO = Path(__file__).resolve().parents[1]


def _profile(tmp_path: Path, endpoint: str):
    return derive_profile(packaged_profile("hil"), tmp_path / "hil.yaml", router=endpoint)


def test_inject_sends_the_command_to_the_emulator_that_listens(tmp_path: Path) -> None:
    endpoint = loopback_endpoint(free_port())
    profile = _profile(tmp_path, endpoint)
    received: list[EmulatorControl] = []
    arrived = threading.Event()

    def on_sample(sample) -> None:
        received.append(decode(sample.payload.to_bytes(), EmulatorControl))
        arrived.set()

    emulator = open_session(peer_config(connect=(), listen=(endpoint,)))  # stands in for the emulator process
    try:
        subscriber = emulator.declare_subscriber(Keys(profile.robot).emulator_control("ur_emulator"), on_sample)
        args = argparse.Namespace(profile=str(profile.path), emulator="ur_emulator", command=["drop", "3"],
                                  timeout=20.0)
        assert cmd_inject(args) == 0
        assert arrived.wait(10.0)
        subscriber.undeclare()
    finally:
        emulator.close()
    assert [m.command for m in received] == ["drop 3"]


def test_inject_with_no_emulator_listening_says_so_and_fails(tmp_path: Path, capsys) -> None:
    profile = _profile(tmp_path, loopback_endpoint(free_port()))  # nothing runs there
    args = argparse.Namespace(profile=str(profile.path), emulator="ur_emulator", command=["estop"], timeout=0.5)
    assert cmd_inject(args) == 1
    err = capsys.readouterr().err
    assert "no emulator 'ur_emulator' listens" in err and "not sent" in err


def test_event_and_plan_reach_the_planner_that_listens(tmp_path: Path) -> None:
    endpoint = loopback_endpoint(free_port())
    profile = _profile(tmp_path, endpoint)
    keys = Keys(profile.robot)
    events: list[PlanEvent] = []
    commands: list[PlanCommand] = []
    planner = open_session(peer_config(connect=(), listen=(endpoint,)))  # stands in for the planner process
    try:
        subs = [planner.declare_subscriber(keys.plan_event, lambda s: events.append(decode(s.payload.to_bytes(),
                                                                                            PlanEvent))),
                planner.declare_subscriber(keys.plan_command, lambda s: commands.append(decode(s.payload.to_bytes(),
                                                                                                PlanCommand)))]
        assert cmd_event(argparse.Namespace(profile=str(profile.path), name=["ball", "taken"], timeout=20.0)) == 0
        assert cmd_plan(argparse.Namespace(profile=str(profile.path), action="pause", timeout=20.0)) == 0
        wait_until(lambda: events and commands, "the event and the command at the planner", timeout_s=10.0)
        for sub in subs:
            sub.undeclare()
    finally:
        planner.close()
    assert [e.name for e in events] == ["ball taken"] and [c.command for c in commands] == ["pause"]
