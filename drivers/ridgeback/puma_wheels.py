"""The state the Ridgeback's ``can`` backend keeps per wheel and per call: what each Puma driver last said, how
each feedback value arrives (requested or streamed), and the results a call of
:class:`~drivers.ridgeback.puma_logic.PumaBaseLogic` hands back to its shell (:class:`Actions`, :class:`Counters`).

Pure data and small decisions on a given time (monotonic seconds); no bus, threads or clock. The rules are the
ones :mod:`drivers.ridgeback.puma_logic` states in its docstring.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import Enum
from typing import Final

from drivers.ridgeback.backend import BaseReading
from mm_description.mecanum import Wheel
from protocols.puma import ids
from protocols.puma.messages import (
    PumaMessage,
    Request,
    StatusControlMode,
    StatusFault,
    StatusPosition,
    StatusPower,
    StatusSpeed,
)

FEEDBACK_VALUES: Final = (StatusSpeed, StatusPosition, StatusFault)
"""What the backend needs of each wheel besides its power flag: requested unless it arrives unrequested."""
STREAM_EVIDENCE: Final = 3
"""Unrequested frames of one value within :data:`STREAM_WINDOW_S` that show the firmware streams it."""
STREAM_WINDOW_S: Final = 1.0
STREAM_LOST_PERIODS: Final = 3.0
"""A streamed value missing for this many of its intervals (and cycles) is requested again."""
MAX_PENDING: Final = 4
"""Requests of one value counted as awaiting a reply (a lost reply is forgotten after this many)."""
ANSWER_SLACK_S: Final = 0.01
"""A frame stamped up to this much before a request still answers it (adapter stamps have 1 ms resolution)."""
STREAM_LOST_MIN_S: Final = 1.0
"""A streamed value is requested again only after missing at least this long [s] (a loaded emulator or firmware
pauses its stream for tenths of a second)."""
MAX_ARRIVAL_AGE_S: Final = 30.0
"""A frame stamped further in the past than this (or in the future) is taken as arrived when read."""

STEP_NAMES: Final = ("power flag", "position reference", "speed reference", "encoder lines", "closed loop",
                     "control mode", "speed P gain", "speed I gain", "speed D gain")
"""The configuration steps of :func:`protocols.puma.sequence.configuration_steps`, for messages."""

CAN_ERR_BUSOFF: Final = 0x40
CAN_ERR_RESTARTED: Final = 0x100
CAN_ERROR_CLASSES: Final = {0x1: "TX timeout", 0x2: "lost arbitration", 0x4: "controller problem",
                            0x8: "protocol violation", 0x10: "transceiver status", 0x20: "no ACK on transmission",
                            CAN_ERR_BUSOFF: "bus off", 0x80: "bus error", CAN_ERR_RESTARTED: "controller restarted"}
"""Error classes of an error frame's id (Linux ``include/uapi/linux/can/error.h``, CAN_ERR_*)."""
FAULT_NAMES: Final = {f.value: f.name for f in ids.Fault}

_EXPECTED_STEP_REPLY: Final = {0: StatusPower, 4: StatusControlMode, 5: StatusControlMode}
"""Steps whose reply is not the written value: the power flag reads back 0, the mode reads back SPEED."""

Frame = tuple[int, bytes]


class State(Enum):
    """What the backend does now."""

    CONFIGURING = "configuring"
    COMMANDING = "commanding"
    FAULTED = "faulted"


def fault_bit_names(bits: int) -> str:
    """The names of a fault status's bits (protocols.puma.ids.Fault), unknown bits in hex."""
    names = [name for value, name in FAULT_NAMES.items() if bits & value]
    unknown = bits & ~sum(FAULT_NAMES)
    if unknown:
        names.append(f"0x{unknown:02X}")
    return ", ".join(names)


def error_frame_words(error_id: int) -> str:
    """An error frame's id in the Linux CAN error classes' names."""
    names = [name for value, name in CAN_ERROR_CLASSES.items() if error_id & value]
    return f"0x{error_id:X} ({', '.join(names) if names else 'unknown class'})"


@dataclass
class ValueFeed:
    """How one value of one driver arrives: as replies to requests, or unrequested (see the module docstring)."""

    pending: int = 0
    """Requests not yet answered (at most :data:`MAX_PENDING`)."""
    unrequested: deque[float] = field(default_factory=deque)
    """Arrivals [s] of frames that answered no request, the last :data:`STREAM_WINDOW_S`."""
    streamed: bool = False
    last_arrival_s: float = -math.inf
    interval_s: float | None = None
    """The typical interval between its unrequested frames [s]."""

    def requested(self) -> None:
        self.pending = min(self.pending + 1, MAX_PENDING)

    def arrived(self, arrival_s: float) -> bool:
        """A frame of this value arrived; True when it shows, for the first time, that the value is streamed."""
        previous_s, self.last_arrival_s = self.last_arrival_s, arrival_s
        if self.pending:
            self.pending -= 1
            return False
        if self.unrequested and previous_s > -math.inf:
            gap = arrival_s - previous_s
            self.interval_s = gap if self.interval_s is None else 0.8 * self.interval_s + 0.2 * gap
        self.unrequested.append(arrival_s)
        while self.unrequested and arrival_s - self.unrequested[0] > STREAM_WINDOW_S:
            self.unrequested.popleft()
        if not self.streamed and len(self.unrequested) >= STREAM_EVIDENCE:
            self.streamed = True
            return True
        return False

    def lost(self, horizon_s: float, period_s: float) -> bool:
        """True (once) when a streamed value has stopped arriving: it is to be requested again."""
        if not self.streamed:
            return False
        wait_s = max(STREAM_LOST_PERIODS * max(self.interval_s or period_s, period_s), STREAM_LOST_MIN_S)
        if horizon_s - self.last_arrival_s <= wait_s:
            return False
        self.streamed, self.pending, self.interval_s = False, 0, None
        self.unrequested.clear()
        return True


@dataclass
class WheelStatus:
    """What one wheel's driver last said, and where its configuration stands."""

    wheel: Wheel
    device: int
    steps: list[tuple[PumaMessage, Request]]
    step: int = 0
    """The configuration step being verified; ``len(steps)`` once configured."""
    last_arrival_s: float = -math.inf
    """Arrival of the driver's last frame [s]."""
    unanswered_s: float | None = None
    """When the first request since the driver's last frame was sent [s]; None: nothing awaited."""
    feeds: dict[type, ValueFeed] = field(default_factory=lambda: {v: ValueFeed() for v in FEEDBACK_VALUES})
    fault_bits: int = 0
    fault_s: float = -math.inf
    """Arrival of the last fault status [s]."""
    position_raw: float | None = None
    """The last 16.16 position [motor revolutions], to follow the wrap."""
    position_revs: float = 0.0
    """The position followed across the wrap [motor revolutions]."""
    last_reply: dict[int, bytes] = field(default_factory=dict)
    """The last data of each reply id, for the start-up error message."""

    @property
    def name(self) -> str:
        return f"{self.wheel.name} (device {self.device})"

    @property
    def configured(self) -> bool:
        return self.step >= len(self.steps)

    def expected_reply(self) -> Frame:
        """The frame that verifies the current step."""
        sent, request = self.steps[self.step]
        reply_type = _EXPECTED_STEP_REPLY.get(self.step)
        if reply_type is StatusPower:
            return StatusPower(self.device, 0).to_frame()
        if reply_type is StatusControlMode:
            return StatusControlMode(self.device, ids.ControlMode.SPEED).to_frame()
        return request.arbitration_id, sent.to_frame()[1]


@dataclass
class Actions:
    """What the shell does after a call: put ``frames`` on the bus, in order, and announce ``reading``."""

    frames: list[Frame] = field(default_factory=list)
    reading: BaseReading | None = None


@dataclass
class Counters:
    """What the backend sent and saw, for tests and the bench."""

    setpoint_frames: int = 0
    request_frames: int = 0
    configuration_frames: int = 0
    frames_received: int = 0
    unrequested_frames: int = 0
    """Feedback frames that answered no request (streamed by the firmware)."""
    undecodable_frames: int = 0
    """Frames with a driver's id that protocols.puma cannot decode."""
    ignored_frames: int = 0
    """Frames that are not from the four drivers (other devices, standard ids, requests, remote frames)."""
    stalls: int = 0
    """Cycles that came more than ``wheel_timeout_s`` after the previous one (the process stalled)."""
    power_resets: int = 0
    """Drivers found restarted (power flag set) while configured."""
    max_lag_s: float = 0.0
    """The largest delay between a frame's arrival and its processing [s]."""
    late_episodes: int = 0
    """Times the frames were read more than ``wheel_timeout_s`` after their arrival."""



def arrival(now_s: float, now_wall_s: float, stamp_wall_s: float | None) -> float:
    """A frame's arrival [s, monotonic] from its interface stamp (wall clock [s]; None or implausible: now)."""
    if stamp_wall_s is None or not math.isfinite(stamp_wall_s):
        return now_s
    age_s = now_wall_s - stamp_wall_s
    if not 0.0 <= age_s <= MAX_ARRIVAL_AGE_S:
        return now_s
    return now_s - age_s
