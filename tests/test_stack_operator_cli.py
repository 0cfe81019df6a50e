"""``htmpc-stack inject``: one EmulatorControl to a running emulator, or a clear error when none listens."""

from __future__ import annotations

import argparse
import threading
from pathlib import Path

from helpers import free_port

from htmpc_stack.cli import cmd_inject
from htmpc_stack.keys import Keys
from htmpc_stack.messages import EmulatorControl, decode
from htmpc_stack.profile import derive_profile
from htmpc_stack.zconfig import loopback_endpoint, open_session, peer_config

REPO = Path(__file__).resolve().parents[1]


def _profile(tmp_path: Path, endpoint: str):
    return derive_profile(REPO / "profiles" / "hil.yaml", tmp_path / "hil.yaml", router=endpoint)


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
