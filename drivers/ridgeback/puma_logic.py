"""The decisions of the Ridgeback's ``can`` backend: a state machine fed frames and time, no bus, threads or clock.

:class:`PumaBaseLogic` is told what arrives (:meth:`~PumaBaseLogic.frame`, with the frame's arrival on the bus),
when the receive side has read everything (:meth:`~PumaBaseLogic.idle`), each cycle (:meth:`~PumaBaseLogic.cycle`)
and each command (:meth:`~PumaBaseLogic.command`); it answers with the frames to put on the bus and the readings to
announce (:class:`Actions`). ``can_backend.py`` is the thin shell: python-can, two threads and a lock.
What it keeps per wheel is :mod:`drivers.ridgeback.puma_wheels`; the readings' arithmetic
:mod:`drivers.ridgeback.wheel_odometry`.
Times are monotonic seconds; a frame's arrival is where the interface stamps it (socketcan: the kernel;
``slcan_tcp``: the adapter's receive timestamp), else when it was read.

Facts it follows (Clearpath, read for facts only: ``ridgeback_robot@edf33be ridgeback_base``, ``puma_motor_driver``):

- Each 25 Hz cycle Clearpath's driver sends the four set-points and requests only each driver's power flag
  (``src/ridgeback_base.cpp:56-92, 111``; ``src/ridgeback_hardware.cpp:129-135, 219-227``); it reads the speed,
  position and current the firmware sends unrequested (``ridgeback_hardware.cpp:87-98``): the explicit requests
  were removed "for updates to puma drivers' firmware" (``ridgeback_robot`` commit 85d2c25, 2015-07-16, and 76d6ab6
  "More updates for new firmware"; before, one of power, speed, position, current was requested of every driver
  each 200 Hz tick). That the firmware streams is inferred from this code, not documented: ``feedback`` says
  whether to rely on it (``streamed``), to poll (``polled``) or to find out per value (``auto``).
- A set power flag (a driver restarted) makes Clearpath's driver configure every driver again and carry on
  (``ridgeback_hardware.cpp:136-154``): ``on_power_reset: reconfigure``; ``fault`` stops instead.
- The configuration sequence and its verification: :func:`protocols.puma.sequence.configuration_steps`.

Decisions:

- Set-points go out at most once a cycle (within 0.75 of a period of the previous ones, a command waits, and the
  newest waiting one goes at the next command or cycle), as Clearpath's host sends them each cycle: with the
  stack's 50 Hz commands that is the vendor's 25 Hz. While commanding, no command for :data:`COMMAND_HOLD_S` sets
  the four to zero once.
- ``auto``: each of speed, position and fault status of each wheel is requested each cycle until
  :data:`STREAM_EVIDENCE` of its frames have arrived unrequested within a second (more frames than requests):
  then it is no longer requested; if it then stops arriving for :data:`STREAM_LOST_PERIODS` of its interval (at
  least as many cycles), it is requested again. The power flag is always requested.
- Silence: a wheel that has sent nothing since a request sent ``wheel_timeout_s`` before the *horizon* is silent.
  The horizon is the newest arrival processed, or the time the receive side found nothing left to read: a frame
  that waits unread never makes its wheel look silent, and a late reply does not make it look alive after the
  fact. The age the fault states is the time since the wheel's last frame arrived.
- Frames read more than ``wheel_timeout_s`` after their arrival are logged (once an episode, with its worst delay
  when it ends; ``counters.late_episodes``, ``counters.max_lag_s``): meanwhile a silent wheel is named that much
  later. It is not a fault: on a loaded 2-core machine the whole process (and every other node) is starved for a
  second at times, and stopping the base then stopped missions that would otherwise complete; the backlog that made
  the silence seconds late (python-can's byte-wise ``slcan`` reader) is gone with ``slcan_tcp``.
- A cycle more than ``wheel_timeout_s`` after the previous one means this process stalled: the silence is then
  measured again from that cycle (interfaces that stamp frames when read would otherwise make every wheel look
  silent).
- Readings: the four wheels' speed samples matched in time (:class:`~drivers.ridgeback.wheel_samples.MatchedSamples`)
  give the twist, stamped at their instant; the positions, followed across the 16.16 wrap and matched the same
  way, give the odometry (the body displacement of the wheel angle increments, integrated on SE(2)).
"""

from __future__ import annotations

import logging
import math
from typing import Final

import numpy as np
from numpy.typing import NDArray

from drivers.ridgeback.can_settings import CanSettings
from drivers.ridgeback.puma_wheels import (
    ANSWER_SLACK_S,
    CAN_ERR_BUSOFF,
    CAN_ERR_RESTARTED,
    FEEDBACK_VALUES,
    STEP_NAMES,
    Actions,
    Counters,
    Frame,
    State,
    WheelStatus,
    arrival,
    error_frame_words,
    fault_bit_names,
)
from drivers.ridgeback.wheel_odometry import WheelOdometry
from drivers.ridgeback.wheel_samples import MatchedSamples, Sample, unwrap_revs
from drivers.ridgeback.wiring import DEVICE_NUMBER, wheel_to_motor_rpm
from mm_description.mecanum import WHEEL_ORDER, Wheel, wheel_speeds_from_twist
from protocols.puma import ids
from protocols.puma.errors import PumaProtocolError
from protocols.puma.messages import (
    PumaMessage,
    Request,
    SpeedSet,
    StatusFault,
    StatusPosition,
    StatusPower,
    StatusSpeed,
    decode,
)
from protocols.puma.sequence import configuration_steps

__all__ = ["COMMAND_HOLD_S", "Actions", "Counters", "PumaBaseLogic", "State", "arrival", "error_frame_words",
           "fault_bit_names"]

COMMAND_HOLD_S: Final = 0.5
"""While commanding, no command for this long [s] sets the four drivers to zero."""
UNDECODABLE_LOGGED: Final = 5
"""The first undecodable frames are logged one by one; the rest are only counted."""
SETPOINT_SPACING: Final = 0.75
"""Set-points go out at most once per this share of a cycle."""


class PumaBaseLogic:
    """The ``can`` backend's decisions (see the module docstring). Not thread-safe: the shell holds a lock."""

    def __init__(self, settings: CanSettings, log: logging.Logger, now_s: float) -> None:
        config = self._config = settings
        self._log = log
        self._period_s = 1.0 / config.status_rate_hz
        self._timeout_s = config.wheel_timeout_s
        self.wheels = [WheelStatus(w, DEVICE_NUMBER[w], configuration_steps(DEVICE_NUMBER[w], config.speed_gains,
                                                                            config.encoder_counts))
                       for w in WHEEL_ORDER]
        self._by_device = {w.device: w for w in self.wheels}
        self.state = State.CONFIGURING
        self.starting = True
        self.counters = Counters()
        self._may_resume = True
        self._fault: str | None = None
        self._fault_since_s = -math.inf
        self._bus_open = False
        self._bus_off = False
        self._horizon_s = now_s
        self._last_cycle_s: float | None = None
        self._lag_since_s: float | None = None
        self._episode_lag_s = 0.0
        self._last_command_s = -math.inf
        self._held = False
        self._last_setpoints_s = -math.inf
        self._waiting_setpoints: list[Frame] | None = None
        self._speeds = MatchedSamples(len(self.wheels), max_gap_s=max(0.25, 3 * self._period_s))
        self._positions = MatchedSamples(len(self.wheels), max_gap_s=max(0.25, 3 * self._period_s))
        self._odometry = WheelOdometry(config, log, now_s)

    # -- queries ---------------------------------------------------------------------------------------------

    @property
    def executing(self) -> bool:
        return self.state is State.COMMANDING

    @property
    def configured(self) -> bool:
        return all(w.configured for w in self.wheels)

    @property
    def odometry(self) -> tuple[float, float, float]:
        """The pose (x [m], y [m], yaw [rad]) integrated from the wheel positions, from the pose at start."""
        return self._odometry.pose

    def streamed(self, wheel: Wheel) -> dict[str, bool]:
        """Which feedback values of ``wheel`` are taken as streamed now (by name: StatusSpeed, ...)."""
        w = self.wheels[WHEEL_ORDER.index(wheel)]
        return {v.__name__: w.feeds[v].streamed for v in FEEDBACK_VALUES}

    def fault(self, now_s: float) -> str | None:
        """The current fault (the first cause, then what is wrong now if that differs); None while not faulted."""
        if self._fault is None:
            return None
        extra = [p for p in self.problems(now_s) if p not in self._fault]
        return "; ".join([self._fault, *(f"now: {p}" for p in extra)])

    def problems(self, now_s: float) -> list[str]:
        """What keeps the drivers from being commanded now; the power flag aside, which the configuration clears."""
        problems = [] if self._bus_open else ["the CAN bus is not open"]
        if self._bus_off:
            problems.append("the CAN bus is off")
        for w in self.wheels:
            if self._horizon_s - w.last_arrival_s > self._timeout_s:
                problems.append(self._silent(w, now_s))
            elif w.fault_bits:
                problems.append(f"{w.name} fault status 0x{w.fault_bits:02X}: {fault_bit_names(w.fault_bits)}")
        return problems

    def start_problems(self) -> list[str]:
        """Why each wheel that is not configured is not (for the start-up error)."""
        out = []
        for w in self.wheels:
            if w.configured:
                continue
            step = f"step {w.step + 1} ({STEP_NAMES[w.step]})"
            if w.last_arrival_s == -math.inf:
                out.append(f"{w.name} did not answer (at {step})")
                continue
            reply_id, _ = w.expected_reply()
            got = w.last_reply.get(reply_id)
            out.append(f"{w.name} did not verify {step}" + (f": read back {got.hex()}" if got is not None else ""))
        return out

    # -- the bus ---------------------------------------------------------------------------------------------

    def bus_opened(self, now_s: float) -> None:
        self._bus_open = True
        self._bus_off = False
        self._horizon_s = max(self._horizon_s, now_s)

    def bus_lost(self, why: str, now_s: float) -> None:
        self._bus_open = False
        self._set_fault(f"CAN bus {self._config.bus_name} lost ({why})", now_s,
                        answering=False)

    def idle(self, now_s: float) -> None:
        """The receive side found nothing left to read at ``now_s``: everything that arrived before is processed."""
        self._horizon_s = max(self._horizon_s, now_s)
        self._end_lag_episode(now_s)

    def frame(self, arbitration_id: int, data: bytes, *, arrival_s: float, stamp_ns: int, now_s: float,
              is_extended: bool = True, is_remote: bool = False, is_error: bool = False) -> Actions:
        """A frame off the bus that arrived at ``arrival_s`` [s] (``stamp_ns`` on the stack clock), read at
        ``now_s`` [s]."""
        self.counters.frames_received += 1
        arrival_s = min(arrival_s, now_s)
        self._horizon_s = max(self._horizon_s, arrival_s)
        actions = Actions()
        self._check_lag(now_s - arrival_s, now_s)
        if is_error:
            self._on_error_frame(arbitration_id, now_s, actions)
            return actions
        if not is_extended or is_remote:
            self.counters.ignored_frames += 1
            return actions
        fields = ids.parse_id(arbitration_id)
        w = self._by_device.get(fields.device_number)
        if w is None or fields.device_type != ids.DeviceType.MOTOR \
                or fields.manufacturer != ids.Manufacturer.LUMINARY_MICRO:
            self.counters.ignored_frames += 1
            return actions
        try:
            message = decode(arbitration_id, data)
        except PumaProtocolError as error:
            self.counters.undecodable_frames += 1
            if self.counters.undecodable_frames <= UNDECODABLE_LOGGED:
                self._log.warning("undecodable frame from %s: %s", w.name, error)
            return actions
        if isinstance(message, Request) or not data:
            self.counters.ignored_frames += 1  # a request or command on a driver's id is not a driver's frame
            return actions
        self._driver_frame(w, message, arbitration_id, data, arrival_s)
        self._status(w, message, arrival_s=arrival_s, stamp_ns=stamp_ns, now_s=now_s, actions=actions)
        return actions

    def _driver_frame(self, w: WheelStatus, message: PumaMessage, arbitration_id: int, data: bytes,
                      arrival_s: float) -> None:
        """A driver's frame: its arrival, the configuration step it verifies, how its value arrives."""
        self._bus_off = False  # a frame arrived: the bus carries traffic
        w.last_arrival_s = max(w.last_arrival_s, arrival_s)
        if w.unanswered_s is not None and arrival_s >= w.unanswered_s - ANSWER_SLACK_S:
            w.unanswered_s = None
        w.last_reply[arbitration_id] = data
        if (self.state is State.CONFIGURING or self.starting) and not w.configured \
                and (arbitration_id, data) == w.expected_reply():
            w.step += 1
            if w.configured:
                self._log.info("%s configured", w.name)
        feed = w.feeds.get(type(message))
        if feed is not None:
            pending = feed.pending
            if feed.arrived(arrival_s) and self._config.feedback == "auto":
                self._log.info("%s: %s arrives unrequested (the firmware streams it): no longer requested",
                               w.name, type(message).__name__)
            if not pending:
                self.counters.unrequested_frames += 1

    def _status(self, w: WheelStatus, message: PumaMessage, *, arrival_s: float, stamp_ns: int, now_s: float,
                actions: Actions) -> None:
        """What a driver's status says: a fault, a restart, a speed or a position (into ``actions``)."""
        if isinstance(message, StatusFault):
            w.fault_bits, w.fault_s = int(message.value), arrival_s
            if message.value and self.state is not State.FAULTED:
                self._set_fault(f"{w.name} fault status 0x{int(message.value):02X}: "
                                f"{fault_bit_names(int(message.value))}", now_s, actions=actions)
        elif isinstance(message, StatusPower):
            if message.value and w.configured and self.state is not State.FAULTED:
                self._power_reset(w, now_s, actions)
        elif isinstance(message, StatusSpeed):
            match = self._speeds.add(WHEEL_ORDER.index(w.wheel), Sample(arrival_s, stamp_ns, float(message.value)))
            if match is not None:
                actions.reading = self._odometry.twist(match.values, match.stamp_ns)
        elif isinstance(message, StatusPosition):
            raw = float(message.value)
            if w.position_raw is not None:
                w.position_revs += unwrap_revs(w.position_raw, raw)
            else:
                w.position_revs = raw
            w.position_raw = raw
            match = self._positions.add(WHEEL_ORDER.index(w.wheel), Sample(arrival_s, stamp_ns, w.position_revs))
            if match is not None:
                self._odometry.positions(match.values, now_s)

    # -- the cycle -------------------------------------------------------------------------------------------

    def cycle(self, now_s: float) -> Actions:
        """One cycle: configuration steps, requests, silence, the command hold, waiting set-points."""
        actions = Actions()
        if not self._bus_open:
            return actions
        stall_s = now_s - self._last_cycle_s if self._last_cycle_s is not None else 0.0
        stalled = stall_s > self._timeout_s
        self._last_cycle_s = now_s
        if stalled:  # this process did not run: the silence is judged from now, not from requests before the stall
            self.counters.stalls += 1
            for w in self.wheels:
                if w.unanswered_s is not None:
                    w.unanswered_s = now_s
            self._log.warning("the CAN cycle came %.2f s after the previous one (this process stalled): the "
                              "drivers' silence is judged from now", stall_s)
        if self.state is State.FAULTED and self._may_resume and not self.problems(now_s) \
                and all(w.fault_s > self._fault_since_s for w in self.wheels):
            self._log.warning("the four Puma drivers answer without a fault: configuring them again")
            self._reset_configuration()
        frames: list[Frame] = []
        if self.state is State.CONFIGURING or self.starting:  # a fault at start-up: the start still completes
            for w in self.wheels:
                if not w.configured:
                    sent, request = w.steps[w.step]
                    frames += [sent.to_frame(), request.to_frame()]
                    self.counters.configuration_frames += 2
                    self._requested(w, now_s)
        for w in self.wheels:
            if w.configured or self.state is State.FAULTED:  # a faulted driver is asked, to see it recover
                for value in self._requested_values(w):
                    frames.append(Request.of(value, w.device).to_frame())
                    if value in w.feeds:
                        w.feeds[value].requested()
                    self.counters.request_frames += 1
                self._requested(w, now_s)
        if self.state is not State.FAULTED and not self.starting and not stalled:
            silent = [self._silent(w, now_s) for w in self.wheels
                      if w.unanswered_s is not None and self._horizon_s - w.unanswered_s > self._timeout_s]
            if silent:
                self._set_fault("; ".join(silent), now_s, actions=actions)
                return actions
        if self.state is State.CONFIGURING and self.configured and all(
                w.fault_s > self._fault_since_s and w.fault_bits == 0 for w in self.wheels):
            actions.frames += self._zero_setpoints(self.wheels)  # a driver may hold one from before
            self._start_commanding(now_s)
        if self.state is State.COMMANDING:
            if not self._held and now_s - self._last_command_s > COMMAND_HOLD_S:
                self._held = True
                self._waiting_setpoints = None
                self._log.warning("no command for %.1f s: the four drivers are set to zero", COMMAND_HOLD_S)
                actions.frames += self._zero_setpoints(self.wheels)
            elif self._waiting_setpoints is not None and self._may_send_setpoints(now_s):
                actions.frames += self._take_setpoints(now_s)
        actions.frames += frames
        return actions

    def _requested_values(self, w: WheelStatus) -> list[type]:
        mode = self._config.feedback
        values: list[type] = []
        for value in FEEDBACK_VALUES:
            feed = w.feeds[value]
            if mode == "auto" and feed.lost(self._horizon_s, self._period_s):
                self._log.warning("%s: %s no longer arrives unrequested: requested again each cycle", w.name,
                                  value.__name__)
            if mode == "polled" or (mode == "auto" and not feed.streamed):
                values.append(value)
        return [*values, StatusPower]

    def _requested(self, w: WheelStatus, now_s: float) -> None:
        if w.unanswered_s is None:
            w.unanswered_s = now_s

    # -- commands --------------------------------------------------------------------------------------------

    def command(self, velocity: NDArray[np.float64], now_s: float) -> Actions:
        """The base twist (vx [m/s], vy [m/s], wz [rad/s]) as the four set-points; nothing while not commanding."""
        c = self._config
        wheel_speeds = wheel_speeds_from_twist(velocity, radius=c.wheel_radius_m, lever=c.wheel_lever_m)
        frames = [SpeedSet(DEVICE_NUMBER[w], wheel_to_motor_rpm(w, float(s), c.gear_ratio))
                  for w, s in zip(WHEEL_ORDER, wheel_speeds, strict=True)]
        if self.state is not State.COMMANDING:
            return Actions()
        self._last_command_s = now_s
        self._held = False
        if any(f.saturated for f in frames):
            self._log.warning("a set-point beyond the 16.16 range is sent clipped: %s", frames)
        self._waiting_setpoints = [f.to_frame() for f in frames]
        if not self._may_send_setpoints(now_s):
            return Actions()
        return Actions(self._take_setpoints(now_s))

    def _may_send_setpoints(self, now_s: float) -> bool:
        return now_s - self._last_setpoints_s >= SETPOINT_SPACING * self._period_s

    def _take_setpoints(self, now_s: float) -> list[Frame]:
        frames, self._waiting_setpoints = self._waiting_setpoints or [], None
        self._last_setpoints_s = now_s
        self.counters.setpoint_frames += len(frames)
        return frames

    def _zero_setpoints(self, wheels: list[WheelStatus]) -> list[Frame]:
        self.counters.setpoint_frames += len(wheels)
        return [SpeedSet(w.device, 0.0).to_frame() for w in wheels]

    # -- faults ----------------------------------------------------------------------------------------------

    def _check_lag(self, lag_s: float, now_s: float) -> None:
        self.counters.max_lag_s = max(self.counters.max_lag_s, lag_s)
        if lag_s <= self._timeout_s:
            self._end_lag_episode(now_s)
            return
        if self._lag_since_s is None:
            self._lag_since_s = now_s
            self.counters.late_episodes += 1
        self._episode_lag_s = max(self._episode_lag_s, lag_s)

    def _end_lag_episode(self, now_s: float) -> None:
        if self._lag_since_s is None:
            return
        self._log.warning("the CAN frames were read up to %.2f s after they arrived, for %.2f s (wheel_timeout_s %g: "
                          "a silent wheel is named that much later)", self._episode_lag_s, now_s - self._lag_since_s,
                          self._timeout_s)
        self._lag_since_s = None
        self._episode_lag_s = 0.0

    def _on_error_frame(self, error_id: int, now_s: float, actions: Actions) -> None:
        words = error_frame_words(error_id)
        if error_id & ~CAN_ERR_RESTARTED == 0:
            self._log.warning("CAN error frame %s", words)
            self._bus_off = False
            return
        if error_id & CAN_ERR_BUSOFF:
            self._bus_off = True
        self._set_fault(f"CAN error frame {words}", now_s, actions=actions)

    def _silent(self, w: WheelStatus, now_s: float) -> str:
        if w.last_arrival_s == -math.inf:
            return f"{w.name} does not answer"
        return (f"{w.name} silent for {now_s - w.last_arrival_s:.2f} s (wheel_timeout_s {self._timeout_s:g}: "
                "no answer to the requests)")

    def _power_reset(self, w: WheelStatus, now_s: float, actions: Actions) -> None:
        self.counters.power_resets += 1
        why = f"{w.name} power flag set: the driver restarted and lost its configuration"
        if self._config.on_power_reset == "fault":
            self._set_fault(why, now_s, actions=actions)
            return
        self._log.warning("%s; configuring every driver again (on_power_reset: reconfigure)", why)
        actions.frames += self._zero_setpoints(self._answering())
        self._reset_configuration()

    def _answering(self) -> list[WheelStatus]:
        return [w for w in self.wheels if self._horizon_s - w.last_arrival_s <= self._timeout_s]

    def _set_fault(self, why: str, now_s: float, *, actions: Actions | None = None, answering: bool = True) -> None:
        """Stop: a zero set-point to every driver still answering (into ``actions``), then none."""
        if self.state is State.FAULTED:
            return
        was = self.state
        self.state = State.FAULTED
        self._fault = why
        self._fault_since_s = now_s
        self._may_resume = self._config.resume_after_fault
        self._waiting_setpoints = None
        self._log.error("Ridgeback stopped (%s): %s%s", was.value, why,
                        "" if self._may_resume else "; stays stopped until restarted (resume_after_fault: false)")
        if actions is not None and answering:
            actions.frames += self._zero_setpoints(self._answering())

    def _reset_configuration(self) -> None:
        """Configure every driver again."""
        self.state = State.CONFIGURING
        self._waiting_setpoints = None
        for w in self.wheels:
            w.step = 0
            w.position_raw = None
        self._speeds.reset()
        self._positions.reset()
        self._odometry.reset()

    def _start_commanding(self, now_s: float) -> None:
        """All four configured and without a fault: command."""
        was = self._fault
        self.state = State.COMMANDING
        self._fault = None
        self._last_command_s = now_s
        self._held = True  # the set-points are zero until the first command
        self._log.warning("commanding the Ridgeback%s", f" again after: {was}" if was else "")
