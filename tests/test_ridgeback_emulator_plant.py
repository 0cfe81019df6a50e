"""The Ridgeback emulator as a stack node on the plant's base (emulators.ridgeback.node), and the profile that uses it.

A scripted plant in the test session stands in for simplant: it records ``plant/cmd/base`` and publishes
``plant/state/base``; the node must turn the drivers' speed set-points (over SLCAN, python-can's client) into
the base twist on the one and report the other as each driver's status speed.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import can
import clearpath_reference as clearpath
import numpy as np
import pytest
from helpers import collecting, fast_peer, running, wait_until

from emulators.ridgeback.node import RidgebackEmulatorNode, RidgebackEmulatorNodeConfig
from htmpc_stack.keys import Keys
from htmpc_stack.messages import BaseTwistCommand, PlantBaseState
from htmpc_stack.profile import load_profile
from htmpc_stack.profiles import packaged_profile
from protocols.puma import ids
from protocols.puma import messages as m
from stackbase.errors import ConfigError

KEYS = Keys("mm1")
REPO = Path(__file__).resolve().parents[1]
COMMANDED = (0.3, 0.1, 0.2)  # vx, vy, wz the drivers are commanded (through wheel set-points)
PLANT = (0.25, -0.05, 0.1)  # what the scripted plant reports


def status_speed(bus: can.BusABC, device: int) -> float | None:
    request = m.Request.of(m.StatusSpeed, device)
    bus.send(can.Message(arbitration_id=request.arbitration_id, data=b"", is_extended_id=True))
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        message = bus.recv(timeout=0.5)
        if message is not None and message.arbitration_id == request.arbitration_id and message.data:
            reply = m.decode(message.arbitration_id, bytes(message.data))
            assert isinstance(reply, m.StatusSpeed)
            return reply.value
    return None


@pytest.mark.realtime
def test_the_emulator_node_drives_the_plant_base_and_reports_its_wheels(router: str, observer: object) -> None:
    config = RidgebackEmulatorNodeConfig(name="ridgeback_emulator", session=fast_peer(router), slcan_port=0,
                                         setpoint_timeout_s=0.5)
    assert config.rate_hz == 100.0
    node = RidgebackEmulatorNode(config)
    emulator = node.emulator
    wheel_speeds = clearpath.wheel_speeds(*COMMANDED)  # Clearpath's host: set-points of the twist
    with collecting(observer, KEYS.plant_cmd_base, BaseTwistCommand) as commands, running(node):  # type: ignore[arg-type]
        publisher = observer.declare_publisher(KEYS.plant_state_base)  # type: ignore[attr-defined]
        bus = can.Bus(interface="slcan", channel=emulator.slcan_channel, bitrate=1000000)
        try:
            wait_until(lambda: emulator.slcan is not None and emulator.slcan.open_channel_count == 1,
                       "the client's channel open", timeout_s=20.0)

            def command_wheels() -> None:
                for wheel in clearpath.WHEELS:
                    device = clearpath.DEVICE[wheel]
                    rpm = clearpath.setpoint_rpm(wheel, wheel_speeds[wheel])
                    for message in (m.SpeedEnable(device) if emulator.device(wheel).mode != ids.ControlMode.SPEED
                                    else None, m.SpeedSet(device, rpm)):
                        if message is not None:
                            arbitration_id, data = message.to_frame()
                            bus.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=True))

            def commanded_on_the_plant() -> bool:
                return bool(commands) and np.allclose((commands[-1].vx, commands[-1].vy, commands[-1].wz), COMMANDED,
                                                      atol=1e-4)

            wait_until(commanded_on_the_plant, "the commanded twist on plant/cmd/base", timeout_s=30.0,
                       retry=command_wheels)

            def plant_reported() -> bool:
                command_wheels()  # keep the watchdog fed
                publisher.put(PlantBaseState(stamp_ns=time.time_ns(), seq=0, x=0.0, y=0.0, yaw=0.0, vx=PLANT[0],
                                             vy=PLANT[1], wz=PLANT[2]).encode())
                rpm = status_speed(bus, clearpath.DEVICE["FR"])
                expected = clearpath.wheel_speeds(*PLANT)["FR"]
                return rpm is not None and abs(clearpath.status_speed_rad_s("FR", rpm) - expected) < 1e-3

            wait_until(plant_reported, "the plant's twist as the FR status speed", timeout_s=30.0)
            # the set-points stop: the watchdog zeroes every wheel, and the plant is commanded to rest
            wait_until(lambda: commands and (commands[-1].vx, commands[-1].vy, commands[-1].wz) == (0.0, 0.0, 0.0),
                       "zero on plant/cmd/base after the set-point watchdog", timeout_s=30.0)
            assert sum(d.counters.watchdog_trips for d in emulator.devices.values()) >= 1
        finally:
            bus.shutdown()
            publisher.undeclare()


def test_emulator_node_settings_are_checked() -> None:
    assert RidgebackEmulatorNodeConfig(name="ridgeback_emulator").slcan_port == 29537
    for bad in ({"slcan_port": 70000}, {"slcan_port": None}, {"setpoint_timeout_s": 0.0},
                {"rate_hz": 100.0, "setpoint_timeout_s": 0.015}, {"can_channel": 3}):
        with pytest.raises(ConfigError):
            RidgebackEmulatorNodeConfig(name="ridgeback_emulator", **bad)  # type: ignore[arg-type]


def test_the_hil_base_profile_runs_the_ridgeback_on_can_against_the_emulator() -> None:
    profile = load_profile(str(packaged_profile("hil-base")))
    ridgeback, emulator, ur10 = (profile.process(name) for name in ("ridgeback", "ridgeback_emulator", "ur10"))
    assert emulator.module == "emulators.ridgeback.node" and ur10.settings["backend"] == "sim"
    assert ridgeback.settings["backend"] == "can" and ridgeback.settings["can_interface"] == "slcan_tcp"
    assert ridgeback.settings["can_channel"] == f"socket://127.0.0.1:{emulator.settings['slcan_port']}"
    assert ridgeback.settings["can_bitrate"] == 1000000
    groups = [list(g) for g in profile.groups]
    assert groups.index(["simplant"]) < groups.index(["ridgeback_emulator"]) < next(
        i for i, g in enumerate(groups) if "ridgeback" in g)


def test_the_emulator_node_checks_its_profile_entry() -> None:
    result = subprocess.run([sys.executable, "-m", "emulators.ridgeback.node", "--profile", "hil-base",
                             "--name", "ridgeback_emulator", "--check"], cwd=REPO, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
