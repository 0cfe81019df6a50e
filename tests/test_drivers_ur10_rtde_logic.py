"""The ``rtde`` backend's decisions (drivers/ur10/rtde_logic.py) on a fake clock: bytes and time in, actions out,
no socket and no thread. The recipes' types are the RTDE guide's (timestamp DOUBLE, actual_q/qd VECTOR6D,
robot_mode and safety_mode INT32, runtime_state UINT32, the registers DOUBLE and INT32), written out here."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from drivers.ur10.rtde_logic import SCRIPT_RETRY_S, RTDELogic
from drivers.ur10.rtde_settings import RTDESettings
from protocols import rtde

LOG = logging.getLogger("test.rtde_logic")
VERSION = 2
OUTPUT_TYPES = ("DOUBLE", "VECTOR6D", "VECTOR6D", "INT32", "INT32", "UINT32", "INT32")
INPUT_TYPES = ("DOUBLE",) * 7 + ("INT32",)
RUNNING, NORMAL, PROTECTIVE_STOP, PLAYING, STOPPED = 7, 1, 3, 2, 1
"""Robot mode RUNNING, safety modes NORMAL and PROTECTIVE_STOP, runtime states PLAYING and STOPPED (RTDE guide)."""


class Controller:
    """The logic under test on a session, fed the controller's packages on a fake clock [s]."""

    def __init__(self, **settings: object) -> None:
        self.settings = RTDESettings(**settings)  # type: ignore[arg-type]
        self.now = 100.0
        self.logic = RTDELogic(self.settings, LOG, self.now)
        f = self.logic.fields
        self.outputs = rtde.Recipe.from_reply(f.outputs, rtde.SetupOutputsReply(1, OUTPUT_TYPES))
        self.inputs = rtde.Recipe.from_reply(f.inputs, rtde.SetupInputsReply(1, INPUT_TYPES))
        zero = self.logic.connected(VERSION, self.outputs, self.inputs, rtde.PacketReader())
        assert self.sent(zero) == ((0.0,) * 6, 0)
        self.t_s = 0.0  # the controller's timestamp

    def package(self, *, robot: int = RUNNING, safety: int = NORMAL, runtime: int = PLAYING,
                echo: int | None = None, dt_s: float = 0.008) -> rtde.DataPackage:
        self.now += dt_s
        self.t_s += dt_s
        values = {"timestamp": self.t_s, "actual_q": (0.1,) * 6, "actual_qd": (0.0,) * 6, "robot_mode": robot,
                  "safety_mode": safety, "runtime_state": runtime,
                  self.logic.fields.echo: self.logic.counter if echo is None else echo}
        return self.outputs.pack(values)

    def feed(self, *packets: rtde.Packet) -> object:
        data = b"".join(rtde.encode(p, VERSION) for p in packets)
        return self.logic.received(data, self.now, int(self.now * 1e9))

    def sent(self, data: bytes) -> tuple[tuple[float, ...], int]:
        """The speeds and the counter of an input package the logic wrote."""
        frames = rtde.PacketReader().feed(data)
        package = rtde.decode_payload(*frames[0], rtde.Sender.CLIENT, VERSION)
        assert isinstance(package, rtde.DataPackage)
        values = self.inputs.unpack(package)
        f = self.logic.fields
        return tuple(float(values[n]) for n in f.speeds), int(values[f.counter])  # type: ignore[arg-type]

    def until_commanding(self) -> None:
        first = self.feed(self.package(runtime=STOPPED))
        assert first.program is not None and "htmpc_speedj" in first.program and len(first.write) == 1
        assert not self.logic.latch.commanding
        self.feed(self.package())
        assert self.logic.latch.commanding and self.logic.fault() is None


def test_the_program_is_sent_once_the_robot_is_ready_then_each_command_carries_the_next_counter() -> None:
    arm = Controller()
    assert arm.logic.command(np.zeros(6)) is None  # not commanding before the program plays
    arm.until_commanding()
    data = arm.logic.command(np.array([0.1, 0.0, -0.2, 0.0, 0.0, 0.3]))
    assert data is not None and arm.sent(data) == ((0.1, 0.0, -0.2, 0.0, 0.0, 0.3), 1)
    actions = arm.feed(arm.package(), arm.package())
    assert [r.q for r in actions.readings] == [(0.1,) * 6] * 2 and actions.program is None


def test_a_program_that_does_not_play_is_sent_again_after_the_retry_time() -> None:
    arm = Controller()
    assert arm.feed(arm.package(runtime=STOPPED)).program is not None
    assert arm.feed(arm.package(runtime=STOPPED, dt_s=SCRIPT_RETRY_S - 0.1)).program is None
    assert arm.feed(arm.package(runtime=STOPPED, dt_s=0.2)).program is not None


def test_an_echo_that_stalls_past_its_timeout_is_a_fault() -> None:
    arm = Controller(echo_timeout_s=0.5)
    arm.until_commanding()
    stuck = arm.logic.counter
    for _ in range(3):
        arm.logic.command(np.zeros(6))
    arm.feed(arm.package(echo=stuck, dt_s=0.4))  # the echo stands still, within the timeout
    assert arm.logic.latch.commanding
    arm.feed(arm.package(echo=stuck, dt_s=0.2))
    assert not arm.logic.latch.commanding
    fault = arm.logic.fault()
    assert fault is not None and "does not echo the command counter" in fault
    assert arm.logic.command(np.zeros(6)) is None


@pytest.mark.parametrize("resume", [False, True])
def test_a_protective_stop_stops_commanding_and_it_resumes_only_if_allowed(resume: bool) -> None:
    arm = Controller(resume_after_fault=resume, program="running")
    arm.feed(arm.package())
    assert arm.logic.latch.commanding
    arm.feed(arm.package(safety=PROTECTIVE_STOP))
    fault = arm.logic.fault()
    assert fault is not None and fault.startswith("safety mode PROTECTIVE_STOP") and not arm.logic.latch.commanding
    arm.feed(arm.package(), arm.package())  # cleared on the pendant
    assert arm.logic.latch.commanding is resume and (arm.logic.fault() is None) is resume


def test_an_error_message_is_a_fault_in_the_robots_words() -> None:
    arm = Controller()
    arm.until_commanding()
    arm.feed(rtde.TextMessage("C153A0: protective stop", "Controller", rtde.MessageLevel.ERROR),
             arm.package(safety=PROTECTIVE_STOP))
    assert arm.logic.fault() == "C153A0: protective stop; robot state: safety mode PROTECTIVE_STOP"
    arm.feed(rtde.TextMessage("just saying", "Controller", rtde.MessageLevel.INFO))
    assert "just saying" not in (arm.logic.fault() or "")


def test_a_package_not_understood_is_skipped_and_lost_framing_drops_the_connection() -> None:
    arm = Controller()
    bad = rtde.DataPackage(1, b"\x00" * 3)  # too short for the recipe
    actions = arm.feed(bad, arm.package())
    assert arm.logic.skips.count == 1 and len(actions.readings) == 1 and actions.drop is None
    dropped = arm.logic.received(b"\x00\x01U", arm.now, 0)  # a size of 1: shorter than the header
    assert dropped.drop is not None and dropped.drop.startswith("protocol error")
