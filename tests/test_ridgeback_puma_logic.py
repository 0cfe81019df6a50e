"""The ``can`` backend's decisions (drivers.ridgeback.puma_logic) on a fake clock: frames in with their arrival,
frames out. Four scripted Puma drivers answer here by hand; times are chosen, nothing sleeps.

Expected values come from Clearpath's formulas (tests/clearpath_reference.py), not from the project's wiring.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import clearpath_reference as clearpath
import numpy as np
import pytest

from drivers.ridgeback.can_settings import CanSettings
from drivers.ridgeback.puma_logic import Actions, PumaBaseLogic, State
from drivers.ridgeback.wheel_samples import MatchedSamples, Sample, unwrap_revs
from protocols.puma import ids
from protocols.puma import messages as m

LOG = logging.getLogger("test_ridgeback_puma_logic")
DEVICES = tuple(clearpath.DEVICE[w] for w in clearpath.WHEELS)
PERIOD_S = 0.04  # 25 Hz


@dataclass
class Rig:
    """The logic and four hand-driven Puma drivers that answer each request at once (1 ms later)."""

    logic: PumaBaseLogic
    now: float = 0.0
    silent: set[int] = field(default_factory=set)
    speeds_rpm: dict[int, float] = field(default_factory=lambda: dict.fromkeys(DEVICES, 0.0))
    sent: list[tuple[float, int, bytes]] = field(default_factory=list)
    readings: list[object] = field(default_factory=list)
    streams_faults: bool = False

    def deliver(self, frame: tuple[int, bytes], arrival: float, now: float | None = None) -> Actions:
        actions = self.logic.frame(*frame, arrival_s=arrival, stamp_ns=int(arrival * 1e9),
                                   now_s=arrival if now is None else now)
        self._note(actions, arrival if now is None else now)
        return actions

    def _note(self, actions: Actions, at: float) -> None:
        self.sent += [(at, i, d) for i, d in actions.frames]
        if actions.reading is not None:
            self.readings.append(actions.reading)

    def answer(self, frames: list[tuple[int, bytes]], at: float) -> None:
        """Each request answered 1 ms later as a configured, fault-free driver would; writes accepted."""
        for arbitration_id, data in frames:
            device = arbitration_id & ids.DEVICE_NUMBER_MASK
            api = arbitration_id & ~ids.DEVICE_NUMBER_MASK
            if data or device in self.silent or api in ids.DATALESS_COMMANDS:
                continue
            value = {m.StatusPower.API: 0, m.StatusFault.API: 0, m.StatusControlMode.API: int(ids.ControlMode.SPEED),
                     m.StatusSpeed.API: self.speeds_rpm[device], m.StatusPosition.API: 0.0}.get(api)
            if value is None:  # a configuration value: read back as written
                written = next(d for _, i, d in reversed(self.sent) if i == arbitration_id and d)
                self.deliver((arbitration_id, written), at + 0.001)
                continue
            message_type = m.VALUE_FRAMES[api]
            self.deliver(message_type(device, value).to_frame(), at + 0.001)  # type: ignore[call-arg]

    def cycle(self, answer: bool = True) -> Actions:
        self.now += PERIOD_S
        actions = self.logic.cycle(self.now)
        self._note(actions, self.now)
        if answer:
            self.answer(actions.frames, self.now)
            if self.streams_faults:  # a firmware that sends its fault status unrequested
                for device in set(DEVICES) - self.silent:
                    self.deliver(m.StatusFault(device, 0).to_frame(), self.now + 0.002)
        return actions

    def until_commanding(self) -> None:
        for _ in range(40):
            self.cycle()
            if self.logic.state is State.COMMANDING:
                self.logic.starting = False
                return
        raise AssertionError(f"not commanding: {self.logic.start_problems()}")


def rig(**settings: object) -> Rig:
    config = CanSettings(wheel_timeout_s=0.2, **settings)  # type: ignore[arg-type]
    logic = PumaBaseLogic(config, LOG, 0.0)
    logic.bus_opened(0.0)
    return Rig(logic, streams_faults=config.feedback == "streamed")


def test_the_configuration_then_commanding_on_a_fake_clock() -> None:
    r = rig()
    r.until_commanding()
    assert r.logic.fault(r.now) is None and r.logic.executing


def test_a_silent_wheel_is_named_with_the_age_of_its_last_frame_on_the_bus() -> None:
    r = rig()
    r.until_commanding()
    r.silent.add(5)  # FL stops answering after its last reply of the previous cycle
    last_fl = r.logic.wheels[0].last_arrival_s
    while r.logic.fault(r.now) is None:
        r.cycle()
        assert r.now - last_fl < 0.2 + 3 * PERIOD_S, "not named in time"
    fault = r.logic.fault(r.now) or ""
    assert fault.startswith(f"FL (device 5) silent for {r.now - last_fl:.2f} s") and "RR" not in fault, fault


def test_an_unread_reply_never_makes_its_wheel_look_silent() -> None:
    """The receive side is 0.3 s behind (more than wheel_timeout_s) for one cycle: the horizon is the newest arrival
    read, so the requests it has not read the answers to yet are not judged; the replies then count."""
    r = rig()
    r.until_commanding()
    backlog: list[tuple[float, tuple[int, bytes]]] = []
    for _ in range(8):  # 0.32 s of cycles whose replies all wait unread
        r.now += PERIOD_S
        for arbitration_id, data in r.logic.cycle(r.now).frames:
            api, device = arbitration_id & ~ids.DEVICE_NUMBER_MASK, arbitration_id & ids.DEVICE_NUMBER_MASK
            if not data and api not in ids.DATALESS_COMMANDS:
                value = 0 if api != m.StatusControlMode.API else int(ids.ControlMode.SPEED)
                backlog.append((r.now + 0.001, m.VALUE_FRAMES[api](device, value).to_frame()))  # type: ignore[call-arg]
    assert r.logic.fault(r.now) is None
    for arrival, frame in backlog:  # read at once (a stall's backlog drains)
        r.deliver(frame, arrival, now=r.now)
    r.logic.idle(r.now)
    r.cycle()
    assert r.logic.fault(r.now) is None and r.logic.executing


def test_frames_read_late_are_aged_from_their_arrival() -> None:
    """A backlog: the replies are read 0.15 s after they arrived (within wheel_timeout_s 0.2): no wheel is silent,
    the readings carry the arrival instant, and the lag is measured."""
    r = rig()
    r.until_commanding()
    for device in DEVICES:
        wheel = next(w for w in clearpath.WHEELS if clearpath.DEVICE[w] == device)
        r.speeds_rpm[device] = clearpath.setpoint_rpm(wheel, 1.0 / clearpath.WHEEL_RADIUS_M)  # 1 m/s forward
    pending: list[tuple[float, tuple[int, bytes]]] = []
    start = r.now + 0.002  # after the replies of the last cycle before
    for _ in range(20):
        r.now += PERIOD_S
        actions = r.logic.cycle(r.now)
        for arbitration_id, data in actions.frames:
            api = arbitration_id & ~ids.DEVICE_NUMBER_MASK
            if not data and api not in ids.DATALESS_COMMANDS:
                device = arbitration_id & ids.DEVICE_NUMBER_MASK
                value = r.speeds_rpm[device] if api == m.StatusSpeed.API else 0
                pending.append((r.now + 0.001, m.VALUE_FRAMES[api](device, value).to_frame()))  # type: ignore[call-arg]
        for arrival, frame in [p for p in pending if p[0] <= r.now - 0.15]:
            r.deliver(frame, arrival, now=r.now)
        pending = [p for p in pending if p[0] > r.now - 0.15]
    assert r.logic.fault(r.now) is None and r.logic.executing
    assert r.logic.counters.max_lag_s == pytest.approx(0.15, abs=0.04)
    moving = [x for x in r.readings if x.stamp_ns / 1e9 > start]  # type: ignore[attr-defined]
    assert len(moving) >= 10 and all(abs(x.vx - 1.0) < 1e-4 for x in moving)  # type: ignore[attr-defined]
    assert max(x.stamp_ns for x in moving) / 1e9 <= r.now - 0.14  # type: ignore[attr-defined]  # the arrival


def test_frames_read_later_than_the_timeout_are_logged_and_the_silence_waits_for_them(
        caplog: pytest.LogCaptureFixture) -> None:
    """The whole process starved for a while: every frame read 0.3 s after its arrival (more than wheel_timeout_s
    0.2). No wheel is taken for silent, nothing faults; the episode is logged with its worst delay once it ends. A
    wheel that is silent meanwhile is named once the frames up to its request + timeout are read."""
    r = rig()
    r.until_commanding()
    with caplog.at_level(logging.WARNING, logger=LOG.name):
        for k in range(40):
            r.now += PERIOD_S
            r.logic.cycle(r.now)
            for device in DEVICES:
                r.deliver(m.StatusPower(device, 0).to_frame(), r.now - 0.3 - 0.001 * (k % 3), now=r.now)
        assert r.logic.fault(r.now) is None and r.logic.counters.late_episodes == 1
        r.logic.idle(r.now)  # caught up
    assert any("read up to 0.30 s after they arrived" in rec.getMessage() for rec in caplog.records)
    assert r.logic.counters.max_lag_s == pytest.approx(0.302, abs=0.001)
    for _ in range(20):  # FR silent while the frames come 0.3 s late: named, late by the lag, with its true age
        r.now += PERIOD_S
        r.logic.cycle(r.now)
        for device in DEVICES:
            if device != 4:
                r.deliver(m.StatusPower(device, 0).to_frame(), r.now - 0.3, now=r.now)
    fault = r.logic.fault(r.now) or ""
    assert fault.startswith("FR (device 4) silent for"), fault


def test_the_four_wheels_samples_are_matched_in_time() -> None:
    """Each wheel streams its speed 50 Hz on its own phase (FL first, the others 5, 10, 15 ms later) while the base
    accelerates: the readings combine the four wheels at one instant, so a pure forward motion shows no yaw."""
    r = rig(feedback="streamed")
    r.until_commanding()
    accel = 2.0  # m/s^2, forward
    phases = {5: 0.0, 4: 0.005, 2: 0.010, 3: 0.015}
    t0 = r.now
    for k in range(50):
        for device, phase in phases.items():
            t = t0 + 0.02 * k + phase
            wheel = next(w for w in clearpath.WHEELS if clearpath.DEVICE[w] == device)
            rpm = clearpath.setpoint_rpm(wheel, accel * (t - t0) / clearpath.WHEEL_RADIUS_M)
            r.deliver(m.StatusSpeed(device, rpm).to_frame(), t)
    moving = [x for x in r.readings if x.stamp_ns / 1e9 >= t0]  # type: ignore[attr-defined]
    assert len(moving) >= 45
    for reading in moving[2:]:
        t = reading.stamp_ns / 1e9  # type: ignore[attr-defined]
        assert reading.vx == pytest.approx(accel * (t - t0), abs=1e-3)  # type: ignore[attr-defined]
        assert abs(reading.wz) < 1e-3 and abs(reading.vy) < 1e-3  # type: ignore[attr-defined]


def test_matched_samples_interpolate_and_unwrap() -> None:
    matched = MatchedSamples(2, max_gap_s=0.1)
    assert matched.add(0, Sample(1.00, 1, 10.0)) is None
    first = matched.add(1, Sample(1.01, 2, 20.0))
    assert first is not None and first.t_s == 1.00 and first.values == (10.0, 20.0)
    assert first.spread_s == pytest.approx(0.01)
    assert matched.add(0, Sample(1.02, 3, 12.0)) is not None  # instant 1.01: wheel 0 interpolated
    assert matched.add(1, Sample(1.03, 4, 22.0)) is not None
    again = matched.add(0, Sample(1.04, 5, 14.0))
    assert again is not None and again.t_s == 1.03 and again.values == pytest.approx((13.0, 22.0))
    assert unwrap_revs(32767.5, -32767.5) == pytest.approx(1.0)
    assert unwrap_revs(-32767.5, 32767.5) == pytest.approx(-1.0)
    assert unwrap_revs(10.0, 12.5) == 2.5


def test_auto_stops_requesting_what_arrives_unrequested_and_asks_again_when_it_stops() -> None:
    r = rig()
    r.until_commanding()
    requested = {api for _, i, d in r.sent[-20:] if not d for api in [i & ~ids.DEVICE_NUMBER_MASK]}
    assert {m.StatusSpeed.API, m.StatusPosition.API, m.StatusFault.API, m.StatusPower.API} <= requested
    for _ in range(10):  # the firmware streams the speed of every wheel at 50 Hz
        actions = r.cycle()
        for half in (0.0, 0.02):
            for device in DEVICES:
                r.deliver(m.StatusSpeed(device, 0.0).to_frame(), r.now + half)
    assert all(r.logic.streamed(x.wheel)["StatusSpeed"] for x in r.logic.wheels)
    actions = r.cycle()
    apis = {i & ~ids.DEVICE_NUMBER_MASK for i, d in actions.frames if not d}
    assert m.StatusSpeed.API not in apis and {m.StatusPosition.API, m.StatusFault.API, m.StatusPower.API} <= apis
    for _ in range(30):  # the stream stops (for more than a second): the speed is requested again
        actions = r.cycle()
    apis = {i & ~ids.DEVICE_NUMBER_MASK for i, d in actions.frames if not d}
    assert m.StatusSpeed.API in apis and not any(r.logic.streamed(w.wheel)["StatusSpeed"] for w in r.logic.wheels)
    assert r.logic.fault(r.now) is None


def test_set_points_go_at_most_once_a_cycle_and_the_newest_waits_for_its_turn() -> None:
    r = rig()
    r.until_commanding()
    first = r.logic.command(np.array([0.1, 0.0, 0.0]), r.now + 0.001)
    assert len(first.frames) == 4
    assert r.logic.command(np.array([0.2, 0.0, 0.0]), r.now + 0.021).frames == []  # too soon: waits
    actions = r.cycle()  # the cycle sends the waiting one
    setpoints = [(i, d) for i, d in actions.frames if i & ~ids.DEVICE_NUMBER_MASK == m.SpeedSet.API]
    expected = clearpath.wheel_speeds(0.2, 0.0, 0.0)
    assert dict((i & ids.DEVICE_NUMBER_MASK, d) for i, d in setpoints) == {
        clearpath.DEVICE[w]: clearpath.fixed16_16(clearpath.setpoint_rpm(w, expected[w])) for w in clearpath.WHEELS}


def test_a_power_reset_reconfigures_or_faults_as_set() -> None:
    r = rig()
    r.until_commanding()
    actions = r.deliver(m.StatusPower(2, 1).to_frame(), r.now + 0.001)
    assert r.logic.state is State.CONFIGURING and r.logic.fault(r.now) is None
    assert sorted(i & ids.DEVICE_NUMBER_MASK for i, _ in actions.frames) == sorted(DEVICES)  # zero set-points
    assert all(d == bytes(4) for _, d in actions.frames)
    r.until_commanding()
    assert r.logic.counters.power_resets == 1 and r.logic.fault(r.now) is None
    r = rig(on_power_reset="fault")
    r.until_commanding()
    r.deliver(m.StatusPower(2, 1).to_frame(), r.now + 0.001)
    assert (r.logic.fault(r.now) or "").startswith("RL (device 2) power flag set")


def test_odometry_from_positions_across_the_wrap_on_a_fake_clock() -> None:
    r = rig(feedback="streamed")
    r.until_commanding()
    revs = {w: clearpath.DIRECTION[w] * 32767.0 for w in clearpath.WHEELS}
    for k in range(41):  # 2 motor revolutions forward over 40 samples, across +-32768
        for w in clearpath.WHEELS:
            value = revs[w] + clearpath.DIRECTION[w] * 2.0 * k / 40
            wrapped = (value + 32768.0) % 65536.0 - 32768.0
            r.deliver(m.StatusPosition(clearpath.DEVICE[w], wrapped).to_frame(), r.now + 0.02 * k)
    x, y, yaw = r.logic.odometry
    expected = 2.0 * 2.0 * math.pi / clearpath.GEAR_RATIO * clearpath.WHEEL_RADIUS_M
    assert x == pytest.approx(expected, rel=1e-9) and abs(y) < 1e-9 and abs(yaw) < 1e-9
