"""Base class of every stack process: session, liveliness, status, typed pub/sub; its runner drives the loop.

Publishers: each :class:`Publisher` attaches its publisher id (the session id and a random suffix) to every
sample as a Zenoh attachment; the wire format of the messages is unchanged. :class:`Latest` tracks the ids
and sequence numbers per key (:class:`~htmpc_stack.runtime.publishers.PublisherTracker`) and reports a key fed
by two sources: two ids publishing at once, or one id whose ``seq`` goes back (two streams under a copied
id). A warning, at most one line per second per key; the counts in :attr:`Node.publisher_switches` and
:attr:`Node.source_conflicts`, which make the node's NodeStatus ``degraded`` while they grow; and the live
evidence in each :class:`~htmpc_stack.runtime.Input` (``conflict``), on which the drivers hold the robot and
the controller commands zero. A publisher that replaces another (a restarted node) is not a second one. The
operator's keys (:attr:`~htmpc_stack.keys.KeyRule.single_source` False: ``htmpc-stack say``, ``plan``,
``event``, ``inject``) are not tracked: two invocations a moment apart are two ids at once, and no intruder.

Payload caps: a subscription drops a payload larger than its key's cap (:func:`htmpc_stack.keys.payload_cap`:
a few KiB for state and commands) before decoding it, counted with the rejected ones; a publisher refuses to
send one.

Threads: Zenoh runs subscription callbacks on its own threads. :class:`Latest` decodes and
validates there (never raising) and hands the newest message to the loop thread under a lock;
everything else, :meth:`Node.step`, the publishers and :meth:`Node.on_shutdown`, runs on the thread
that called :meth:`Node.run`.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import FrameType
from typing import Any, ClassVar

import zenoh

from htmpc_stack.keys import NAME_PATTERN, NAME_RULE, Keys
from htmpc_stack.messages import M, NodeState, NodeStatus, clip_detail
from htmpc_stack.pubsub import ANONYMOUS_PUBLISHER, REJECT_LOG_PERIOD_S, Latest, Publisher
from htmpc_stack.runtime import Runner, runner_for
from htmpc_stack.runtime.publishers import PUBLISHER_FORGET_S
from htmpc_stack.zconfig import SessionConfig, open_session, peer_config
from stackbase.checks import Number, Text
from stackbase.errors import ConfigError
from stackbase.settings import Settings, setting

MAX_RATE_HZ = 10_000.0
"""Fastest loop a node may request [Hz]."""
__all__ = ["ANONYMOUS_PUBLISHER", "MAX_RATE_HZ", "PUBLISHER_FORGET_S", "REJECT_LOG_PERIOD_S", "Latest", "Node",
           "NodeConfig", "Publisher"]


NAME = Text(NAME_PATTERN.pattern, NAME_RULE)
"""The kind of a node's, a robot's or a device's name: one key chunk (:data:`htmpc_stack.keys.NAME_PATTERN`)."""
RATE = Number(lo=0.0, hi=MAX_RATE_HZ, lo_open=True, hi_open=True, unit="Hz")
"""The kind of a loop rate ``rate_hz`` [Hz], for a node that redeclares it with its own doc."""


@dataclass(frozen=True, kw_only=True)
class NodeConfig(Settings):
    """Bus settings of a node; a node's own typed configuration extends this class (:mod:`stackbase.settings`).

    ``rate_hz`` [Hz] is the loop rate, ``status_period_s`` [s] the NodeStatus period.
    """

    name: str = setting(NAME, doc="the process's name in the profile (the node's key chunk)")
    rate_hz: float = setting(RATE, doc="loop rate")
    robot: str = setting(NAME, "mm1", "the robot's name (from the profile)")
    session: SessionConfig = field(default_factory=peer_config)
    status_period_s: float = setting(Number(lo=0.0, lo_open=True, unit="s"), 1.0, "NodeStatus period")

    def __post_init__(self) -> None:
        """Raise :class:`~stackbase.errors.SettingError` naming the first invalid setting."""
        super().__post_init__()
        if not isinstance(self.session, SessionConfig):
            raise ConfigError(f"session: expected a SessionConfig, got {type(self.session).__name__}")

    def preflight(self) -> None:
        """Checks beyond the settings' own, run before any process starts (``--check``): e.g. that the
        files a setting names load. None by default."""


class Node:
    """Base class of a stack process.

    Construction opens the session and publishes a ``starting`` NodeStatus; a subclass then declares
    its subscriptions and publishers in its own ``__init__``. :meth:`run` declares the liveliness token
    ``@alive/<name>`` (the node is alive while it runs), has its :attr:`runner` call :meth:`step` (every
    ``1 / rate_hz`` seconds on a fixed schedule in real time, back to back in lockstep), publishes NodeStatus
    every ``status_period_s``, and on :meth:`stop`, SIGINT or SIGTERM calls :meth:`close`.
    """

    def __init__(self, config: NodeConfig) -> None:
        self.config = config
        self.keys = Keys(config.robot)
        self.log = logging.getLogger(f"{__name__}.{config.name}")
        self._stop = threading.Event()
        self._status_requested = threading.Event()
        self._signalled: signal.Signals | None = None  # set by handlers, which must not take locks
        self._closed = False
        # The one real-time/lockstep decision: a configuration with ``lockstep: true`` runs its ticks back
        # to back on simulated time (each waits for its own inputs), any other on the wall clock's schedule.
        self.runner: Runner = runner_for(rate_hz=config.rate_hz, lockstep=bool(getattr(config, "lockstep", False)),
                                         waits_for_instants=self.waits_for_instants)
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

    waits_for_instants: ClassVar[bool] = False
    """In lockstep: True if :meth:`step` itself waits for the inputs of each simulated instant (the runner then
    calls it back to back); False if the node's lockstep work happens as messages arrive and :meth:`step` is
    housekeeping, called at ``rate_hz``."""

    def degraded(self) -> bool:
        """True reports the node ``degraded`` in the NodeStatus about to be published (e.g. stale inputs).

        Called on the loop thread once per status period; deadline misses, dropped messages and publisher
        switches (a key with two publishers) in the period report ``degraded`` regardless.
        """
        return False

    def request_status(self) -> None:
        """Publish the NodeStatus at the next tick instead of at the end of the period (e.g. a device fault
        that the controller must see now); safe from any thread."""
        self._status_requested.set()

    def status_detail(self) -> str | None:
        """Why the node is degraded, in words, for the NodeStatus about to be published; None: nothing to say.

        Called on the loop thread right after :meth:`degraded`. A driver returns its device's fault here in the
        device's own words; the shell adds the period's publisher switches (a key with two publishers).
        """
        return None

    # Declarations.
    def subscribe(self, key: str, msg_type: type[M],
                  on_message: Callable[[M], None] | None = None) -> Latest[M]:
        """Receive ``msg_type`` messages on ``key`` (wildcards allowed) into a :class:`Latest`;
        ``on_message`` is a cheap hook run on Zenoh's thread for each valid message (see :class:`Latest`)."""
        inbox = Latest(key, msg_type, self.log, on_message)
        self._subscribers.append(self._session.declare_subscriber(key, inbox.on_sample))
        self._inboxes.append(inbox)
        return inbox

    def subscribe_raw(self, key: str, handler: Callable[[zenoh.Sample], None]) -> None:
        """Receive every sample on ``key`` (wildcards allowed) undecoded: ``handler`` runs on Zenoh's thread,
        must be cheap and must not raise (the recorder queues the payload). Undeclared at :meth:`close`."""
        self._subscribers.append(self._session.declare_subscriber(key, handler))

    def publisher(self, key: str, msg_type: type[M], *, express: bool = False) -> Publisher[M]:
        """A publisher of ``msg_type`` on ``key``; ``express`` sends without batching (commands).

        Under congestion Zenoh drops what it cannot queue (the right thing in real time, where a newer
        sample follows). A node on the lockstep runner blocks instead: there a
        lost message would stall the run or change it.
        """
        block = self.runner.blocking_publishers
        return Publisher(self._session, key, msg_type, self.now_ns, express=express, block=block)

    def now_ns(self) -> int:
        """The stack clock [ns since the Unix epoch] used to stamp messages: wall time by default."""
        return time.time_ns()

    # Statistics.
    @property
    def deadline_misses(self) -> int:
        """Ticks whose work overran the period, since start."""
        return self.runner.deadline_misses

    @property
    def dropped_messages(self) -> int:
        """Received payloads rejected by decoding or validation, since start."""
        return sum(inbox.rejected for inbox in self._inboxes)

    @property
    def publisher_switches(self) -> int:
        """Messages, over all subscriptions, from a second live publisher of their key (see :class:`Latest`)."""
        return sum(inbox.publisher_switches for inbox in self._inboxes)

    @property
    def source_conflicts(self) -> int:
        """Messages, over all subscriptions, that showed a second source on their key (see :class:`Latest`)."""
        return sum(inbox.source_conflicts for inbox in self._inboxes)

    def input_conflict(self) -> str | None:
        """Live evidence of a second source on a key this node subscribes to, in words (the first found), or
        None."""
        return next((c for c in (inbox.conflict() for inbox in self._inboxes) if c is not None), None)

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
        window_start = time.monotonic()
        status_due = window_start + self.config.status_period_s
        window_ticks = 0
        window_faults = self._faults()

        last_rate_hz = 0.0

        def tick() -> None:
            nonlocal window_start, status_due, window_ticks, window_faults, last_rate_hz
            tick_start = time.monotonic()
            periodic = tick_start >= status_due
            if periodic or self._status_requested.is_set():
                self._status_requested.clear()
                faults = self._faults()
                degraded = self.degraded()
                state: NodeState = "running" if faults == window_faults and not degraded else "degraded"
                detail = _status_detail(self.status_detail() if degraded else None, window_faults, faults,
                                        self.input_conflict())
                if periodic:  # a requested status between two periods reports the last period's rate
                    last_rate_hz = window_ticks / (tick_start - window_start)
                self._publish_status(state, rate_hz=last_rate_hz, detail=detail)
                if periodic:
                    window_start, window_ticks, window_faults = tick_start, 0, faults
                    status_due = tick_start + self.config.status_period_s
            self.step()
            window_ticks += 1

        self.log.info("running at %g Hz (%s)", self.config.rate_hz, type(self.runner).__name__)
        self.runner.run(tick, self._stop, lambda: self.stopping)
        if self._signalled is not None:
            self.log.info("%s received, stopping", self._signalled.name)

    def _faults(self) -> tuple[int, ...]:
        return self.deadline_misses, self.dropped_messages, self.publisher_switches, self.source_conflicts

    def _publish_status(self, state: NodeState, *, rate_hz: float, detail: str | None = None) -> None:
        self._status.publish(
            node=self.config.name,
            state=state,
            rate_hz=rate_hz,
            deadline_misses=self.deadline_misses,
            dropped_messages=self.dropped_messages,
            detail=None if detail is None else clip_detail(detail),
        )


def _status_detail(own: str | None, before: tuple[int, ...], after: tuple[int, ...],
                   conflict: str | None = None) -> str | None:
    """The NodeStatus detail: the node's own words, then publisher switches if there were any in the period, then
    the evidence of a second source (``conflict``) if more came in the period (deadline misses and drops have
    their own fields). ``before``/``after``: (misses, drops, switches[, conflicts])."""
    parts = [own] if own else []
    switches = after[2] - before[2]
    if switches > 0:
        parts.append(f"{switches} message{'s' if switches > 1 else ''} from a second publisher of a key")
    if conflict is not None and len(after) > 3 and after[3] > before[3] and (own is None or conflict not in own):
        parts.append(f"second source: {conflict}")
    return "; ".join(parts) or None
