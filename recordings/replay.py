"""Replay a recording on the bus: its stack messages, with their original timing (``htmpc-stack replay``).

Each message is published on its recorded key with its recorded payload bytes (stamps unchanged) and the
Zenoh attachment :data:`REPLAY_PUBLISHER_ID`, so the stack sees a distinct publisher. Messages follow their
recorded receive-time spacing divided by ``speed`` (``speed=None``: as fast as possible).

Source replacement (``only``): only the keys under the given prefixes (relative to the robot root, e.g.
``state/``, ``mocap/``) are replayed; the rest of the stack runs live on them. In lockstep the live
controller waits for the inputs of each simulated instant, and keeps only the newest of each, so a replay
must never run ahead of it. The rule (:func:`step_barriers`): before a replayed message is published, the
live stack must have requested the plant steps (``plant/step/request``, by ``commands_stamp_ns``) that
came before it in the recording, namely the newest recorded step request that was received before it
*and* whose instant is earlier than the message's own instant (``transmit_stamp_ns`` for a pose or body,
else ``stamp_ns``); the smaller of the two. The controller requests the step of instant t only once it
has served t (all of t's inputs in, commands out), so the state of t+1 is published only after the live
controller has consumed the state of t. See docs/REPLAY.md.
"""

from __future__ import annotations

import bisect
import json
import logging
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from htmpc_stack.keys import PREFIX, Keys, check_name
from htmpc_stack.messages import MessageError, PlantStepRequest, decode
from htmpc_stack.zconfig import SessionConfig, open_session
from recordings.source import (
    RecordedMessage,
    RecordingSummary,
    RecordingUnreadableError,
    iter_recorded,
    read_summary,
)
from stackbase.errors import StackError
from stackbase.units import NS_PER_S

REPLAY_PUBLISHER_ID = "replay"
"""The publisher id (Zenoh attachment) of every replayed sample."""
STEP_REQUEST_KEY = "plant/step/request"
"""Relative key of the lockstep step requests the replay waits for."""
log = logging.getLogger(__name__)


class ReplayStalledError(StackError, RuntimeError):
    """In lockstep, the live stack did not request the plant step a replayed message waits for in time."""


@dataclass(frozen=True)
class ReplayOptions:
    """What to replay and how.

    ``speed``: recorded spacing divided by it (None: no pacing). ``start_s`` / ``end_s`` [s]: the span, from
    the recording's first message. ``topics``: keys (full, or relative to the robot root). ``only``: key
    prefixes relative to the robot root (source replacement). ``robot``: whose keys (default: the
    recording's only robot). ``lockstep``: wait for the live stack's step requests (None: when ``only`` is
    given, the recording has step requests and they are not replayed). ``loops``: how many passes (None:
    until stopped). ``lockstep_wait_s`` [s]: longest wait for one step request.
    """

    speed: float | None = 1.0
    start_s: float | None = None
    end_s: float | None = None
    topics: tuple[str, ...] | None = None
    only: tuple[str, ...] | None = None
    robot: str | None = None
    lockstep: bool | None = None
    loops: int | None = 1
    lockstep_wait_s: float = 60.0

    def __post_init__(self) -> None:
        if self.speed is not None and not self.speed > 0:
            raise ValueError(f"speed must be > 0, got {self.speed}")
        if self.loops is not None and self.loops < 1:
            raise ValueError(f"loops must be >= 1, got {self.loops}")
        if self.start_s is not None and self.end_s is not None and self.end_s <= self.start_s:
            raise ValueError(f"the end ({self.end_s} s) must come after the start ({self.start_s} s)")


@dataclass
class ReplayPlan:
    """The resolved replay: the recording's robot, the keys replayed, the span [ns, log time], the barriers."""

    path: Path
    robot: str
    topics: tuple[str, ...]
    start_ns: int
    end_ns: int
    lockstep: bool
    summary: RecordingSummary
    step_log: list[tuple[int, int]] = field(default_factory=list)
    """Lockstep: the recorded step requests as (log time, commands_stamp_ns), in log-time order."""


@dataclass
class ReplayResult:
    published: int = 0
    loops: int = 0
    waits: int = 0
    """Lockstep: replayed messages that waited for a step request of the live stack."""


Sink = Callable[[RecordedMessage], None]
"""Where a replay sends its messages (:class:`BusSink`, a test's list)."""


def robots_of(topics: Iterable[str]) -> set[str]:
    """The robots whose key spaces the topics belong to (``<PREFIX>/<robot>/...``, see htmpc_stack.keys)."""
    return {t.split("/")[2] for t in topics if t.startswith(f"{PREFIX}/") and t.count("/") >= 3}


def plan_replay(path: str | Path, options: ReplayOptions) -> ReplayPlan:
    """Check the recording and the options against each other; raises :class:`RecordingUnreadableError` (file,
    unknown topics) or ``ValueError`` (options)."""
    summary = read_summary(path)
    robots = robots_of(summary.channels)
    if options.robot is not None:
        robot = check_name(options.robot, "robot")
        if robot not in robots:
            raise RecordingUnreadableError(f"{path}: no keys of robot {robot!r}; robots: {', '.join(sorted(robots))}")
    elif len(robots) == 1:
        robot = next(iter(robots))
    elif not robots:
        raise RecordingUnreadableError(f"{path}: no stack keys ({PREFIX}/<robot>/...) in the recording")
    else:
        raise RecordingUnreadableError(f"{path}: keys of several robots ({', '.join(sorted(robots))}): pick one "
                                       "with --robot")
    root = Keys(robot).root
    own = sorted(t for t in summary.channels if t.startswith(f"{root}/"))
    topics = own
    if options.topics is not None:
        wanted = [t if t.startswith(f"{PREFIX}/") else f"{root}/{t.lstrip('/')}" for t in options.topics]
        summary.check_topics(wanted)
        topics = sorted(set(wanted) & set(own))
    if options.only is not None:
        prefixes = [f"{root}/{p.strip('/')}" for p in options.only]
        empty = [p for p, full in zip(options.only, prefixes, strict=True)
                 if not any(t == full or t.startswith(f"{full}/") for t in own)]
        if empty:
            raise RecordingUnreadableError(f"{path}: no keys under {', '.join(empty)} (relative to {root}); the "
                                           f"recording has: {', '.join(t.removeprefix(root + '/') for t in own)}")
        topics = [t for t in topics if any(t == p or t.startswith(f"{p}/") for p in prefixes)]
    if not topics:
        raise RecordingUnreadableError(f"{path}: nothing to replay with these options")
    if summary.start_ns is None or summary.end_ns is None:
        raise RecordingUnreadableError(f"{path}: the recording holds no messages")
    start_ns = summary.start_ns + (0 if options.start_s is None else round(options.start_s * NS_PER_S))
    end_ns = summary.end_ns + 1 if options.end_s is None else summary.start_ns + round(options.end_s * NS_PER_S)
    step_key = f"{root}/{STEP_REQUEST_KEY}"
    has_steps = step_key in summary.channels and step_key not in topics
    lockstep = options.lockstep if options.lockstep is not None else (options.only is not None and has_steps)
    if lockstep and not has_steps:
        raise RecordingUnreadableError(f"{path}: lockstep replay needs the recorded {step_key} (not replayed)")
    if lockstep and options.loops != 1:
        raise ValueError("a lockstep replay cannot loop: simulated time does not go back")
    plan = ReplayPlan(Path(path), robot, tuple(topics), start_ns, end_ns, lockstep, summary)
    if lockstep:
        for m in iter_recorded(path, [step_key], start_ns, end_ns):
            try:
                plan.step_log.append((m.log_time_ns, decode(m.data, PlantStepRequest).commands_stamp_ns))
            except MessageError as exc:
                log.warning("skipping a damaged step request in the recording: %s", exc)
    return plan


def message_instant(data: bytes) -> int | None:
    """The simulated instant a payload belongs to [ns]: its ``transmit_stamp_ns`` if it has one (a pose or
    a tracked body is transmitted at the instant), else its ``stamp_ns``; None if neither is readable."""
    try:
        obj = json.loads(data)
    except ValueError:
        return None
    if not isinstance(obj, dict):
        return None
    value = obj.get("transmit_stamp_ns", obj.get("stamp_ns"))
    return value if isinstance(value, int) else None


def step_barriers(plan: ReplayPlan,
                  messages: Iterable[RecordedMessage]) -> Iterator[tuple[RecordedMessage, int | None]]:
    """Each message with the step instant [ns] the live stack must have requested before it is published
    (None: no wait): the smaller of the newest step request recorded before it and the newest recorded step
    instant earlier than its own instant (see the module docstring)."""
    steps = plan.step_log
    instants = sorted({s for _, s in steps})

    i = 0
    last_logged: int | None = None
    for m in messages:
        while i < len(steps) and steps[i][0] <= m.log_time_ns:
            last_logged = steps[i][1] if last_logged is None else max(last_logged, steps[i][1])
            i += 1
        instant = message_instant(m.data)
        by_stamp: int | None = None
        if instant is not None:
            k = bisect.bisect_left(instants, instant)
            by_stamp = instants[k - 1] if k > 0 else None
        if last_logged is None or by_stamp is None:
            yield m, None
        else:
            yield m, min(last_logged, by_stamp)


class StepGate:
    """Lockstep: the newest ``commands_stamp_ns`` of the live stack's step requests; :meth:`wait_for` blocks
    until it reaches an instant. Feed it with :meth:`on_request` (any thread)."""

    def __init__(self) -> None:
        self._condition = threading.Condition()
        self.requested_ns: int | None = None

    def on_request(self, request: PlantStepRequest) -> None:
        with self._condition:
            if self.requested_ns is None or request.commands_stamp_ns > self.requested_ns:
                self.requested_ns = request.commands_stamp_ns
            self._condition.notify_all()

    def reached(self, instant_ns: int) -> bool:
        with self._condition:
            return self.requested_ns is not None and self.requested_ns >= instant_ns

    def wait_for(self, instant_ns: int, timeout_s: float, stop: Callable[[], bool] = lambda: False) -> bool:
        deadline = time.monotonic() + timeout_s
        with self._condition:
            while self.requested_ns is None or self.requested_ns < instant_ns:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or stop():
                    return False
                self._condition.wait(min(remaining, 0.05))
        return True


def time_progress(label: str = "replay", stream: Any = None) -> Callable[[float, float], None]:
    """A one-line progress bar on stderr, the look of the experiments' (``label [####  ] 1.2/3.4 s``); drawn
    while stderr is a terminal, and once at the end otherwise."""
    out = sys.stderr if stream is None else stream
    interactive = out.isatty()
    last = [-1.0]

    def report(done_s: float, total_s: float) -> None:
        final = done_s >= total_s
        now = time.monotonic()
        if (interactive and (final or now - last[0] >= 0.1)) or final:
            last[0] = now
            fraction = 1.0 if total_s <= 0 else min(1.0, done_s / total_s)
            bar = "#" * int(30 * fraction)
            out.write(f"{label} [{bar:<30}] {min(done_s, total_s):.1f}/{total_s:.1f} s{chr(10) if final else chr(13)}")
            out.flush()

    return report


def run_replay(plan: ReplayPlan, options: ReplayOptions, sink: Sink, *, gate: StepGate | None = None,
               clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep,
               stop: Callable[[], bool] = lambda: False,
               progress: Callable[[float, float], None] | None = None) -> ReplayResult:
    """Send the plan's messages to ``sink`` with their recorded spacing / speed (on ``clock`` [s], waiting with
    ``sleep``); in lockstep, each waits on ``gate`` for its step barrier first (then the pacing restarts from
    it). Returns when done, or when ``stop()``. Raises :class:`ReplayStalledError` if a step does not come
    within ``options.lockstep_wait_s``."""
    if plan.lockstep and gate is None:
        raise ValueError("a lockstep replay needs a StepGate")
    result = ReplayResult()
    span_s = (plan.end_ns - 1 - plan.start_ns) / NS_PER_S if plan.end_ns > plan.start_ns else 0.0
    while (options.loops is None or result.loops < options.loops) and not stop():
        messages: Iterable[RecordedMessage] = iter_recorded(plan.path, plan.topics, plan.start_ns, plan.end_ns)
        anchor: tuple[float, int] | None = None  # (clock [s], log time [ns]) the pacing counts from
        paired: Iterable[tuple[RecordedMessage, int | None]] = (
            step_barriers(plan, messages) if plan.lockstep else ((m, None) for m in messages))
        for message, barrier in paired:
            if stop():
                return result
            if barrier is not None and gate is not None and not gate.reached(barrier):
                result.waits += 1
                if not gate.wait_for(barrier, options.lockstep_wait_s, stop):
                    if stop():
                        return result
                    raise ReplayStalledError(
                        f"the live stack did not request the plant step of t = {barrier / NS_PER_S:.3f} s within "
                        f"{options.lockstep_wait_s:g} s (newest request: "
                        f"{'none' if gate.requested_ns is None else f'{gate.requested_ns / NS_PER_S:.3f} s'}); "
                        f"is the controller running in lockstep on this bus?")
                anchor = None  # the live stack set the pace: count on from here
            if anchor is None:
                anchor = (clock(), message.log_time_ns)
            elif options.speed is not None:
                due = anchor[0] + (message.log_time_ns - anchor[1]) / NS_PER_S / options.speed
                delay = due - clock()
                if delay > 0:
                    sleep(delay)
            sink(message)
            result.published += 1
            if progress is not None:
                progress((message.log_time_ns - plan.start_ns) / NS_PER_S, span_s)
        result.loops += 1
    if progress is not None:
        progress(span_s, span_s)
    return result


class BusSink:
    """Publishes replayed messages on Zenoh: one publisher per key, attachment :data:`REPLAY_PUBLISHER_ID`,
    blocking under congestion (nothing dropped). With ``gate``, subscribes it to the robot's step requests."""

    def __init__(self, config: SessionConfig, topics: dict[str, str], *, robot: str,
                 gate: StepGate | None = None) -> None:
        self._session = open_session(config)
        self._attachment = REPLAY_PUBLISHER_ID.encode()
        self._subscriber: Any = None
        try:
            if gate is not None:
                def on_request(sample: zenoh.Sample) -> None:
                    try:
                        gate.on_request(decode(sample.payload.to_bytes(), PlantStepRequest))
                    except MessageError as exc:
                        log.warning("ignoring a step request: %s", exc)

                self._subscriber = self._session.declare_subscriber(f"{Keys(robot).root}/{STEP_REQUEST_KEY}",
                                                                    on_request)
            self._publishers = {
                topic: self._session.declare_publisher(
                    topic, encoding=zenoh.Encoding.APPLICATION_JSON.with_schema(schema) if schema else
                    zenoh.Encoding.APPLICATION_JSON, express=True,
                    congestion_control=zenoh.CongestionControl.BLOCK)
                for topic, schema in topics.items()}
        except BaseException:
            self._session.close()
            raise

    def wait_for_subscribers(self, timeout_s: float) -> list[str]:
        """Wait up to ``timeout_s`` [s] until every key has a subscriber on the bus (a put before discovery is
        lost); the keys still without one."""
        deadline = time.monotonic() + timeout_s
        while True:
            # MatchingStatus.matching at run time (zenoh 1.10's stub says bool)
            missing = [t for t, p in self._publishers.items() if not getattr(p.matching_status, "matching", False)]
            if not missing or time.monotonic() >= deadline:
                return missing
            time.sleep(0.02)

    def __call__(self, message: RecordedMessage) -> None:
        self._publishers[message.topic].put(message.data, attachment=self._attachment)

    def close(self) -> None:
        for publisher in self._publishers.values():
            publisher.undeclare()
        if self._subscriber is not None:
            self._subscriber.undeclare()
        self._session.close()
