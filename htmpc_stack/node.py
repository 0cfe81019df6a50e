"""Base class of every stack process: session, liveliness, periodic loop, status, typed pub/sub.

Threads: Zenoh runs subscription callbacks on its own threads. :class:`Latest` decodes and
validates there (never raising) and hands the newest message to the loop thread under a lock;
everything else, :meth:`Node.step`, the publishers and :meth:`Node.on_shutdown`, runs on the thread
that called :meth:`Node.run`.
"""

from __future__ import annotations

import logging
import math
import signal
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from types import FrameType
from typing import Any, Generic

import zenoh

from htmpc_stack.keys import Keys, check_name
from htmpc_stack.messages import M, MessageError, NodeState, NodeStatus, decode
from htmpc_stack.zconfig import SessionConfig, open_session, peer_config

MAX_RATE_HZ = 10_000.0
"""Fastest loop a node may request [Hz]."""
REJECT_LOG_PERIOD_S = 1.0
"""At most one log line per subscription per this period about rejected payloads [s]."""


@dataclass(frozen=True, kw_only=True)
class NodeConfig:
    """Bus settings of a node; a node's own typed configuration extends this class.

    ``rate_hz`` [Hz] is the loop rate, ``status_period_s`` [s] the NodeStatus period.
    """

    name: str
    rate_hz: float
    robot: str = "mm1"
    session: SessionConfig = field(default_factory=peer_config)
    status_period_s: float = 1.0

    def __post_init__(self) -> None:
        check_name(self.name, "node")
        check_name(self.robot, "robot")
        for name, upper in (("rate_hz", MAX_RATE_HZ), ("status_period_s", math.inf)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < upper:
                raise ValueError(f"{name} {value!r}: expected a number in (0, {upper})")
        if not isinstance(self.session, SessionConfig):
            raise ValueError(f"session: expected a SessionConfig, got {type(self.session).__name__}")


class Latest(Generic[M]):
    """Newest valid message of one subscription, safe to read from any thread.

    With a wildcard key, :meth:`by_key` keeps the newest message of each matching key. ``on_message``,
    if given, is called with every valid message once it is stored, on Zenoh's thread: it must be cheap
    and must not raise (e.g. set a :class:`threading.Event`).
    """

    def __init__(self, key: str, msg_type: type[M], log: logging.Logger,
                 on_message: Callable[[M], None] | None = None) -> None:
        self.key = key
        self.msg_type = msg_type
        self._log = log
        self._on_message = on_message
        self._lock = threading.Lock()
        self._latest: M | None = None
        self._by_key: dict[str, M] = {}
        self._received_at = -math.inf
        self._received = 0
        self._rejected = 0
        self._logged_at = -math.inf

    def get(self) -> M | None:
        """The newest valid message, or None before the first."""
        with self._lock:
            return self._latest

    def by_key(self) -> dict[str, M]:
        """The newest valid message of each key seen (a copy)."""
        with self._lock:
            return dict(self._by_key)

    def age_s(self) -> float:
        """Time since the newest valid message arrived [s, monotonic]; inf before the first."""
        with self._lock:
            return time.monotonic() - self._received_at

    @property
    def received(self) -> int:
        """Valid messages received."""
        with self._lock:
            return self._received

    @property
    def rejected(self) -> int:
        """Payloads dropped because they failed decoding or validation."""
        with self._lock:
            return self._rejected

    def on_sample(self, sample: zenoh.Sample) -> None:
        """Zenoh callback: decode, validate and store the sample; count and log rejects; never raise."""
        if sample.kind != zenoh.SampleKind.PUT:
            return
        key = str(sample.key_expr)
        try:
            message = decode(sample.payload.to_bytes(), self.msg_type)
        except Exception as error:  # whatever fails, the payload is dropped and Zenoh's thread lives on
            self._reject(key, error)
            return
        with self._lock:
            self._latest = message
            self._by_key[key] = message
            self._received_at = time.monotonic()
            self._received += 1
        if self._on_message is not None:
            self._on_message(message)

    def _reject(self, key: str, error: Exception) -> None:
        now = time.monotonic()
        with self._lock:
            self._rejected += 1
            total = self._rejected
            if now - self._logged_at < REJECT_LOG_PERIOD_S:
                return
            self._logged_at = now
        self._log.warning(
            "rejected a payload on %s (%d so far): %s",
            key,
            total,
            error,
            exc_info=not isinstance(error, MessageError),  # a traceback only for unexpected failures
        )


class Publisher(Generic[M]):
    """Publishes messages of one type on one key, stamping and numbering them.

    Thread-safe: ``seq`` assignment and sending happen under a lock, so two threads may publish.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        msg_type: type[M],
        clock_ns: Callable[[], int],
        *,
        express: bool,
        block: bool = False,
    ) -> None:
        self.key = key
        self.msg_type = msg_type
        self._clock_ns = clock_ns
        self._seq = 0
        self._lock = threading.Lock()
        encoding = zenoh.Encoding.APPLICATION_JSON.with_schema(msg_type.__name__)
        congestion = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
        self._publisher = session.declare_publisher(key, encoding=encoding, express=express,
                                                    congestion_control=congestion)

    def publish(self, *, stamp_ns: int | None = None, **fields: Any) -> M:
        """Build, validate and send a message; returns it.

        ``fields`` are the message's own fields; ``seq`` is assigned here and ``stamp_ns`` [ns]
        defaults to the node clock now (pass it for the time of a measurement).
        Raises MessageError, sending nothing, if the fields are invalid.
        """
        with self._lock:
            stamp = self._clock_ns() if stamp_ns is None else stamp_ns
            message = self.msg_type(stamp_ns=stamp, seq=self._seq, **fields)
            self._publisher.put(message.encode())
            self._seq += 1
        return message


class TickSchedule:
    """Fixed-rate tick times ``start_s + k * period_s`` [s, monotonic clock]: no drift.

    A tick whose work ends after the next tick is due has overrun: a deadline miss. The schedule
    then skips the ticks already past instead of bursting to catch up.
    """

    def __init__(self, period_s: float, start_s: float) -> None:
        self.period_s = period_s
        self.start_s = start_s
        self._k = 0

    @property
    def due_s(self) -> float:
        """When the current tick is (or was) due [s]."""
        return self.start_s + self._k * self.period_s

    def done(self, end_s: float) -> bool:
        """The current tick's work ended at ``end_s`` [s]: move to the next tick; True if it overran."""
        return self.skip_to(end_s) > 0

    def skip_to(self, end_s: float) -> int:
        """Like :meth:`done`, returning how many ticks were skipped because the work ended after them."""
        k = self._k
        overran = end_s > self.start_s + (k + 1) * self.period_s
        self._k = math.ceil((end_s - self.start_s) / self.period_s) if overran else k + 1
        return self._k - k - 1

    def shift(self, delay_s: float) -> None:
        """Move every tick from now on ``delay_s`` [s] later (>= 0): a phase correction, never a burst."""
        if not 0.0 <= delay_s < math.inf:
            raise ValueError(f"a tick schedule moves only later, by a finite time: {delay_s!r}")
        self.start_s += delay_s


class PhaseLock:
    """Keeps a fixed-rate tick just ahead of a periodic input, so that waiting for it costs little.

    A tick that waits for the first input sample after it is due observes ``wait_s``, the time from the
    due time to that sample's arrival. Where the tick and input periods are not multiples of each other
    the waits repeat in a short pattern; the smallest of the last ``window`` waits is how late the grid
    could be moved with every one of them still arriving after its tick. :meth:`observe` returns the
    correction (move the grid later) that brings that smallest wait to ``target_s``; waits within
    ``tolerance_s`` of the target need none. Corrections only ever delay ticks (a tick that came after
    its sample would wait a whole input period), so the grid stays put once locked.
    """

    def __init__(self, target_s: float, tolerance_s: float, window: int = 4) -> None:
        if not 0.0 <= target_s < math.inf or not 0.0 < tolerance_s < math.inf or window < 1:
            raise ValueError("PhaseLock: target_s >= 0, tolerance_s > 0 and window >= 1 expected")
        self.target_s = target_s
        self.tolerance_s = tolerance_s
        self._waits: deque[float] = deque(maxlen=window)

    def observe(self, wait_s: float | None) -> float:
        """Record one tick's wait [s] (None: no sample came); the delay to apply to the grid [s], or 0."""
        if wait_s is None or not math.isfinite(wait_s):
            self._waits.clear()  # the input paused: relearn its phase
            return 0.0
        self._waits.append(max(0.0, wait_s))
        if len(self._waits) < (self._waits.maxlen or 1):
            return 0.0
        excess = min(self._waits) - self.target_s
        if excess <= self.tolerance_s:
            return 0.0
        self._waits.clear()  # the pattern after the correction is a new one
        return excess


class Node:
    """Base class of a stack process.

    Construction opens the session and publishes a ``starting`` NodeStatus; a subclass then declares
    its subscriptions and publishers in its own ``__init__``. :meth:`run` declares the liveliness token
    ``@alive/<name>`` (the node is alive while it runs), calls :meth:`step` every ``1 / rate_hz`` seconds on a
    fixed schedule, publishes NodeStatus every ``status_period_s``, and on :meth:`stop`, SIGINT or
    SIGTERM calls :meth:`close`.
    """

    def __init__(self, config: NodeConfig) -> None:
        self.config = config
        self.keys = Keys(config.robot)
        self.log = logging.getLogger(f"{__name__}.{config.name}")
        self._stop = threading.Event()
        self._signalled: signal.Signals | None = None  # set by handlers, which must not take locks
        self._closed = False
        self._deadline_misses = 0
        self._inboxes: list[Latest[Any]] = []
        self._subscribers: list[zenoh.Subscriber[None]] = []
        self._session = open_session(config.session)
        self._token: zenoh.LivelinessToken | None = None  # declared by run(): alive means serving
        try:
            self._status = self.publisher(self.keys.status(config.name), NodeStatus)
            self._publish_status("starting", rate_hz=0.0)
        except BaseException:
            self._session.close()
            raise

    # Hooks for subclasses.
    def step(self) -> None:
        """One loop tick: read the inboxes, compute, publish. Runs on the loop thread."""

    def on_shutdown(self) -> None:
        """Called once on the loop thread before the session closes: e.g. command zero."""

    paced = True
    """True: :meth:`step` runs every ``1 / rate_hz`` on a fixed schedule. False: back to back, for a step
    that itself waits for its inputs (a lockstep node following simulated time); no deadlines then."""

    def degraded(self) -> bool:
        """True reports the node ``degraded`` in the NodeStatus about to be published (e.g. stale inputs).

        Called on the loop thread once per status period; deadline misses and dropped messages in the
        period report ``degraded`` regardless.
        """
        return False

    # Declarations.
    def subscribe(self, key: str, msg_type: type[M],
                  on_message: Callable[[M], None] | None = None) -> Latest[M]:
        """Receive ``msg_type`` messages on ``key`` (wildcards allowed) into a :class:`Latest`;
        ``on_message`` is a cheap hook run on Zenoh's thread for each valid message (see :class:`Latest`)."""
        inbox = Latest(key, msg_type, self.log, on_message)
        self._subscribers.append(self._session.declare_subscriber(key, inbox.on_sample))
        self._inboxes.append(inbox)
        return inbox

    def publisher(self, key: str, msg_type: type[M], *, express: bool = False) -> Publisher[M]:
        """A publisher of ``msg_type`` on ``key``; ``express`` sends without batching (commands).

        Under congestion Zenoh drops what it cannot queue (the right thing in real time, where a newer
        sample follows). A lockstep node (a configuration with ``lockstep: true``) blocks instead: there a
        lost message would stall the run or change it.
        """
        block = bool(getattr(self.config, "lockstep", False))
        return Publisher(self._session, key, msg_type, self.now_ns, express=express, block=block)

    def now_ns(self) -> int:
        """The stack clock [ns since the Unix epoch] used to stamp messages: wall time by default."""
        return time.time_ns()

    # Statistics.
    @property
    def deadline_misses(self) -> int:
        """Ticks whose work overran the period, since start."""
        return self._deadline_misses

    @property
    def dropped_messages(self) -> int:
        """Received payloads rejected by decoding or validation, since start."""
        return sum(inbox.rejected for inbox in self._inboxes)

    # Lifecycle.
    def run(self, *, handle_signals: bool = True) -> None:
        """Loop until :meth:`stop` (or SIGINT/SIGTERM if ``handle_signals``), then :meth:`close`.

        Signal handlers can only be installed from the main thread; pass ``handle_signals=False``
        to run a node on another thread.
        """
        if self._closed:
            raise RuntimeError(f"node {self.config.name} is closed")
        previous: dict[signal.Signals, Any] = {}
        try:
            if handle_signals:
                for signum in (signal.SIGINT, signal.SIGTERM):
                    previous[signum] = signal.signal(signum, self._on_signal)
            # Alive only once constructed and with its handlers in place: a supervisor that sees the token
            # and then stops the node gets a clean shutdown, never a KeyboardInterrupt in a constructor.
            self._token = self._session.liveliness().declare_token(self.keys.own_alive(self.config.name))
            self._loop()
        finally:
            try:
                self.close()  # under our handlers still: a second Ctrl-C cannot cut on_shutdown short
            finally:
                for restored, handler in previous.items():
                    signal.signal(restored, signal.SIG_DFL if handler is None else handler)

    def stop(self) -> None:
        """Ask the loop to end after the current tick; safe from any thread."""
        self._stop.set()

    @property
    def stopping(self) -> bool:
        """The loop has been asked to end (:meth:`stop`, SIGINT, SIGTERM): a step that waits should return."""
        return self._stop.is_set() or self._signalled is not None

    def close(self) -> None:
        """Call :meth:`on_shutdown`, publish a ``stopping`` status, undeclare all, close the session.

        Idempotent. :meth:`run` calls it on the loop thread; call it directly only for a node that
        never ran or whose :meth:`run` has returned.
        """
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        try:
            self.on_shutdown()
        finally:
            self._publish_status("stopping", rate_hz=0.0)
            for subscriber in self._subscribers:
                subscriber.undeclare()
            if self._token is not None:
                self._token.undeclare()
            self._session.close()
            self.log.info("closed")

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        # Runs on the main thread between two bytecodes, possibly inside Event.wait holding the
        # Event's lock: only set a flag. The loop sees it within one period.
        self._signalled = signal.Signals(signum)

    def _loop(self) -> None:
        schedule = TickSchedule(1.0 / self.config.rate_hz, time.monotonic())
        window_start = schedule.start_s
        status_due = window_start + self.config.status_period_s
        window_ticks = 0
        window_faults = self._faults()
        self.log.info("running at %g Hz", self.config.rate_hz)
        while not (self._stop.is_set() or self._signalled is not None):
            tick_start = time.monotonic()
            if tick_start >= status_due:
                faults = self._faults()
                state: NodeState = "running" if faults == window_faults and not self.degraded() else "degraded"
                self._publish_status(state, rate_hz=window_ticks / (tick_start - window_start))
                window_start, window_ticks, window_faults = tick_start, 0, faults
                status_due = tick_start + self.config.status_period_s
            self.step()
            window_ticks += 1
            if not self.paced:
                continue  # the step waits for its own inputs (lockstep): no period, no deadline
            if schedule.done(time.monotonic()):
                self._deadline_misses += 1
            self._stop.wait(max(0.0, schedule.due_s - time.monotonic()))
        if self._signalled is not None:
            self.log.info("%s received, stopping", self._signalled.name)

    def _faults(self) -> tuple[int, int]:
        return self._deadline_misses, self.dropped_messages

    def _publish_status(self, state: NodeState, *, rate_hz: float) -> None:
        self._status.publish(
            node=self.config.name,
            state=state,
            rate_hz=rate_hz,
            deadline_misses=self._deadline_misses,
            dropped_messages=self.dropped_messages,
        )
