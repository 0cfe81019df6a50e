"""The Ridgeback driver as a process (``python -m drivers.ridgeback``, backend ``can``) against the Ridgeback
emulator as a process (``python -m emulators.ridgeback``, first-order wheels), over SLCAN and Zenoh.

The test plays the controller on ``cmd/base/twist`` (every 20 ms) and reads ``state/base/odom`` and
``status/ridgeback``; it watches the CAN bus as one more SLCAN client of the emulator (every frame a client
sends reaches the others: the driver's set-points, the drivers' replies) and asks the four drivers for their
speed itself, so the wheels are seen while the driver is frozen. Faults go to the emulator as control lines on
its stdin. Wall-clock waits are generous polls; nothing asserts a duration.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import can
import clearpath_reference as clearpath
import pytest
from helpers import collecting, free_port, wait_until

from htmpc_stack.keys import Keys
from htmpc_stack.messages import BaseOdometry, BaseTwistCommand, NodeStatus
from htmpc_stack.zconfig import loopback_endpoint, open_session, peer_config, router_config
from mm_description.mecanum import Wheel
from protocols.puma.errors import PumaProtocolError
from protocols.puma.messages import Request, SpeedSet, StatusSpeed, decode

pytestmark = [pytest.mark.realtime, pytest.mark.slow]

KEYS = Keys("mm1")
REPO = Path(__file__).resolve().parents[1]
LEASE_MS = 3000
"""Longer than the helpers' 1 s: the frozen driver's Zenoh session outlives the freeze."""
DEVICE_WHEEL = {number: Wheel[name] for name, number in clearpath.DEVICE.items()}  # Clearpath's numbering
PROFILE = """\
robot: mm1
router: {router}
lease_ms: {lease_ms}
groups: [[ridgeback]]
processes:
  ridgeback:
    module: drivers.ridgeback
    hardware: true
    settings: {{backend: can, can: {{interface: slcan, channel: "{channel}", options: {{sleep_after_open: 0}},
                                   startup_timeout_s: 30.0, wheel_timeout_s: 1.0}}}}
"""
# wheel_timeout_s 1 s, not the robot's 0.2 s: on a loaded 2-core machine the emulator process itself stalls for
# tenths of a second, which the driver would rightly take for silent wheel drivers.


def stop_process(process: subprocess.Popen[bytes], timeout_s: float = 20.0) -> int:
    """SIGCONT (in case it is frozen) and SIGTERM by its PID; SIGKILL if it does not exit."""
    if process.poll() is None:
        os.kill(process.pid, signal.SIGCONT)
        os.kill(process.pid, signal.SIGTERM)
    try:
        return process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.kill(process.pid, signal.SIGKILL)
        return process.wait()


@dataclass
class BusWatch:
    """One more SLCAN client on the emulator's bus: the last set-point and measured speed of each wheel."""

    channel: str
    setpoint_rpm: dict[Wheel, float] = field(default_factory=dict)
    setpoints: list[tuple[Wheel, float]] = field(default_factory=list)
    speed_rpm: dict[Wheel, float] = field(default_factory=dict)
    speed_count: dict[Wheel, int] = field(default_factory=lambda: dict.fromkeys(Wheel, 0))

    def __post_init__(self) -> None:
        self._bus = can.Bus(interface="slcan", channel=self.channel, sleep_after_open=0)
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._receive, daemon=True),
                         threading.Thread(target=self._ask, daemon=True)]
        for thread in self._threads:
            thread.start()

    def wheel_speeds(self) -> dict[Wheel, float]:
        """The wheels' measured speeds [rad/s, positive rolling forward], from the drivers' speed status read as
        Clearpath's driver reads it (tests/clearpath_reference.py)."""
        return {w: clearpath.status_speed_rad_s(w.name, rpm) for w, rpm in self.speed_rpm.items()}

    def _ask(self) -> None:
        while not self._stop.wait(0.05):  # the speed of each wheel, whatever the driver does
            for device in DEVICE_WHEEL:
                arbitration_id, data = Request.of(StatusSpeed, device).to_frame()
                self._bus.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=True))

    def _receive(self) -> None:
        while not self._stop.is_set():
            msg = self._bus.recv(timeout=0.05)
            if msg is None or not msg.is_extended_id or not msg.data:
                continue
            try:
                message = decode(msg.arbitration_id, bytes(msg.data))
            except PumaProtocolError:
                continue
            wheel = DEVICE_WHEEL.get(message.device)
            if wheel is None:
                continue
            if isinstance(message, SpeedSet):
                self.setpoint_rpm[wheel] = float(message.value)
                self.setpoints.append((wheel, float(message.value)))
            elif isinstance(message, StatusSpeed):
                self.speed_rpm[wheel] = float(message.value)
                self.speed_count[wheel] += 1

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        self._bus.shutdown()


class Commander:
    """Publishes one base twist command every 20 ms on a thread while ``twist`` is set."""

    def __init__(self, session: object) -> None:
        self._publisher = session.declare_publisher(KEYS.cmd_base_twist, express=True)  # type: ignore[attr-defined]
        self.twist: tuple[float, float, float] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        seq = 0
        while not self._stop.wait(0.02):
            if self.twist is not None:
                vx, vy, wz = self.twist
                self._publisher.put(BaseTwistCommand(stamp_ns=time.time_ns(), seq=seq, vx=vx, vy=vy, wz=wz).encode())
                seq += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._publisher.undeclare()


@dataclass
class Rig:
    emulator: subprocess.Popen[bytes]
    emulator_out: list[str]
    driver: subprocess.Popen[bytes]
    session: object
    bus: BusWatch
    log: Path

    def control(self, line: str) -> None:
        """A fault control line on the emulator's stdin; waits for its ``ok:`` answer."""
        assert self.emulator.stdin is not None
        count = len(self.emulator_out)
        self.emulator.stdin.write(f"{line}\n".encode())
        self.emulator.stdin.flush()
        wait_until(lambda: any(o.startswith(("ok:", "error:")) for o in self.emulator_out[count:]),
                   f"the emulator's answer to {line!r}", timeout_s=10.0)
        assert f"ok: {line}" in self.emulator_out[count:], self.emulator_out[count:]


def _read_lines(stream: IO[bytes], lines: list[str]) -> None:
    for raw in stream:
        lines.append(raw.decode().strip())


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[Rig]:
    with open(tmp_path / "emulator.log", "wb") as err:
        emulator = subprocess.Popen([sys.executable, "-m", "emulators.ridgeback", "--slcan-port", "0", "--exit-on-eof",
                                     "--setpoint-timeout-s", "0.2", "--tau-s", "0.05"], cwd=REPO,
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=err)
    out: list[str] = []
    assert emulator.stdout is not None
    threading.Thread(target=_read_lines, args=(emulator.stdout, out), daemon=True).start()
    started: list[object] = []
    driver: subprocess.Popen[bytes] | None = None
    statuses: dict[str, int] = {}
    try:
        wait_until(lambda: "ready" in out or emulator.poll() is not None, "the emulator's port", timeout_s=60.0)
        assert "ready" in out, (out, (tmp_path / "emulator.log").read_text())
        channel = next(line.split()[1] for line in out if line.startswith("slcan "))
        endpoint = loopback_endpoint(free_port())
        profile = tmp_path / "profile.yaml"
        profile.write_text(PROFILE.format(router=endpoint, lease_ms=LEASE_MS, channel=channel))
        router = open_session(router_config([endpoint], lease_ms=LEASE_MS, scouting_delay_ms=0))
        started.append(router)
        session = open_session(peer_config([endpoint], lease_ms=LEASE_MS, scouting_delay_ms=0))
        started.append(session)
        bus = BusWatch(channel)
        started.append(bus)
        log = tmp_path / "ridgeback.log"
        with open(log, "wb") as driver_out:
            driver = subprocess.Popen([sys.executable, "-m", "drivers.ridgeback", "--profile", str(profile),
                                       "--name", "ridgeback"], cwd=REPO, stdout=driver_out, stderr=subprocess.STDOUT)
        yield Rig(emulator, out, driver, session, bus, log)
    finally:
        if driver is not None:
            statuses["ridgeback"] = stop_process(driver)
        for thing in reversed(started):
            thing.close()  # type: ignore[attr-defined]
        if emulator.stdin is not None:
            emulator.stdin.close()  # --exit-on-eof; SIGTERM in case
        statuses["emulator"] = stop_process(emulator)
    assert statuses == {"ridgeback": 0, "emulator": 0}, (statuses, (tmp_path / "ridgeback.log").read_text())


def expected_wheels(twist: tuple[float, float, float]) -> dict[Wheel, float]:
    """Clearpath's wheel speeds of the twist (mecanum_drive_controller.cpp:266-269)."""
    return {Wheel[name]: speed for name, speed in clearpath.wheel_speeds(*twist).items()}


def wheels_at(bus: BusWatch, expected: dict[Wheel, float], tolerance: float = 0.03) -> bool:
    speeds = bus.wheel_speeds()
    return len(speeds) == 4 and all(abs(speeds[w] - expected[w]) <= tolerance * max(1.0, abs(expected[w]))
                                    for w in Wheel)


def at_rest(bus: BusWatch) -> bool:
    speeds = bus.wheel_speeds()
    return len(speeds) == 4 and all(abs(s) < 1e-3 for s in speeds.values())


# The textbook mecanum pattern (REP 103; w_FL = (vx - vy - k wz) / r, ...): sign of FL, FR, RL, RR.
PATTERNS = [((0.2, 0.0, 0.0), (1, 1, 1, 1)),     # forward: all four roll forward
            ((0.0, 0.2, 0.0), (-1, 1, 1, -1)),   # to the left: the diagonals FR, RL forward, FL, RR back
            ((0.0, 0.0, 0.3), (-1, 1, -1, 1))]   # counter-clockwise: the right side forward, the left back


def test_a_twist_step_turns_the_wheels_in_the_mecanum_pattern_and_a_frozen_driver_is_stopped_by_the_watchdog(
        rig: Rig) -> None:
    bus = rig.bus
    commander = Commander(rig.session)
    try:
        with collecting(rig.session, KEYS.state_base_odom, BaseOdometry) as odom:  # type: ignore[arg-type]
            wait_until(lambda: "commanding the Ridgeback" in rig.log.read_text(), "the four drivers configured",
                       timeout_s=60.0)
            wait_until(lambda: odom, "state/base/odom", timeout_s=60.0)
            for twist, signs in PATTERNS:
                commander.twist = twist
                expected = expected_wheels(twist)
                assert tuple(int(s > 0) - int(s < 0) for s in (expected[w] for w in Wheel)) == signs
                wait_until(lambda e=expected: wheels_at(bus, e), f"the wheels at {twist}", timeout_s=30.0)  # type: ignore[misc]
                wait_until(lambda t=twist: all(abs(a - b) < 0.01 for a, b in  # type: ignore[misc]
                                               zip((odom[-1].vx, odom[-1].vy, odom[-1].wz), t, strict=True)),
                           f"state/base/odom showing {twist}", timeout_s=30.0)
                assert odom[-1].x is None  # the twist only: the pose comes from motion capture
            # The driver freezes: no set-point comes, each Puma driver's watchdog stops its motor.
            assert not at_rest(bus)
            os.kill(rig.driver.pid, signal.SIGSTOP)
            try:
                wait_until(lambda: at_rest(bus), "the emulator's set-point watchdog to stop the wheels",
                           timeout_s=30.0)
            finally:
                os.kill(rig.driver.pid, signal.SIGCONT)
            # Thawed, the driver sends set-points again and the wheels follow the commands again.
            commander.twist = (0.2, 0.0, 0.0)
            wait_until(lambda: wheels_at(bus, expected_wheels((0.2, 0.0, 0.0))), "motion after the freeze",
                       timeout_s=30.0)
            commander.twist = (0.0, 0.0, 0.0)
            wait_until(lambda: at_rest(bus) and abs(odom[-1].vx) < 1e-3, "rest", timeout_s=30.0)
    finally:
        commander.close()
    assert "backend fault" not in rig.log.read_text()


def test_a_silent_wheel_driver_stops_all_four_and_makes_the_driver_degraded_naming_it(rig: Rig) -> None:
    bus = rig.bus
    commander = Commander(rig.session)
    try:
        with collecting(rig.session, KEYS.status("ridgeback"), NodeStatus) as statuses:  # type: ignore[arg-type]
            wait_until(lambda: statuses and statuses[-1].state == "running" and
                       "commanding the Ridgeback" in rig.log.read_text(), "a running driver", timeout_s=60.0)
            commander.twist = (0.2, 0.0, 0.0)
            wait_until(lambda: wheels_at(bus, expected_wheels((0.2, 0.0, 0.0))), "the wheels turning",
                       timeout_s=30.0)
            seen = len(bus.setpoints)
            rig.control("silence FL")
            wait_until(lambda: statuses[-1].state == "degraded" and statuses[-1].detail is not None,
                       "the driver degraded, saying why", timeout_s=30.0)
            mark = len(bus.setpoints)
            detail = statuses[-1].detail
            assert detail is not None and "FL (device 5)" in detail and "silent" in detail, detail
            # The others are set to zero and stop; the silent one stops by its own watchdog.
            wait_until(lambda: all(bus.setpoint_rpm.get(w) == 0.0 for w in (Wheel.FR, Wheel.RL, Wheel.RR)),
                       "zero set-points to FR, RL, RR", timeout_s=10.0)
            after = bus.setpoints[seen:]
            assert any(w is Wheel.FR and v == 0.0 for w, v in after)
            wait_until(lambda: all(abs(s) < 1e-3 for w, s in bus.wheel_speeds().items() if w is not Wheel.FL),
                       "FR, RL, RR at rest", timeout_s=30.0)
            # Still commanded, the driver sends no more set-points (it stays stopped: resume_after_fault false).
            time.sleep(0.5)
            assert all(v == 0.0 for _, v in bus.setpoints[mark:]), bus.setpoints[mark:]
            assert statuses[-1].state == "degraded"
    finally:
        commander.close()
    text = rig.log.read_text()
    assert "Ridgeback stopped (commanding): FL (device 5) silent" in text, text
