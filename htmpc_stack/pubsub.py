"""Typed subscriptions and publishers of a node: :class:`Latest` (the newest message of a key, decoded and validated
on Zenoh's thread, its publishers tracked) and :class:`Publisher` (stamped, numbered, its id attached).

How publishers are told apart, payload caps and threads: see :mod:`htmpc_stack.node`, which re-exports both.
"""

from __future__ import annotations

import logging
import math
import secrets
import threading
import time
from collections.abc import Callable
from typing import Any, Generic

import zenoh

from htmpc_stack.keys import payload_cap, single_source
from htmpc_stack.locked import Locked
from htmpc_stack.messages import M, MessageError, decode
from htmpc_stack.runtime import Input
from htmpc_stack.runtime.publishers import PublisherTracker

REJECT_LOG_PERIOD_S = 1.0
"""At most one log line per subscription per this period about rejected payloads [s]."""
ANONYMOUS_PUBLISHER = "anonymous"
"""The publisher id of a sample without one (a plain ``session.put``, a tool outside the stack)."""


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
        self._oversized = 0
        self._logged_at = -math.inf
        self._caps: dict[str, tuple[int, bool]] = {}  # key -> its payload cap [bytes], whether one source feeds it
        self._tracker = PublisherTracker()
        self._switch_logged_at: dict[str, float] = {}
        self._conflict_logged_at: dict[str, float] = {}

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

    def snapshot(self) -> Input[M]:
        """The newest message, its age [s] and the count received, as one consistent :class:`Input`."""
        with self._lock:
            now = time.monotonic()
            return Input(self._latest, now - self._received_at, self._received, self._tracker.conflict(now))

    def conflict(self) -> str | None:
        """Live evidence that a key of this subscription is fed by two sources, in words, or None (see
        :mod:`htmpc_stack.runtime.publishers`)."""
        with self._lock:
            return self._tracker.conflict(time.monotonic())

    received: Locked[int] = Locked("_received", "Valid messages received.")
    rejected: Locked[int] = Locked("_rejected", "Payloads dropped because they failed decoding or validation.")
    oversized: Locked[int] = Locked("_oversized",
                                    "Payloads dropped undecoded because they exceeded their key's cap (counted in "
                                    ":attr:`rejected` too).")

    @property
    def publisher_switches(self) -> int:
        """Valid messages that came from a publisher other than the previous message's on the same key while
        that one is still publishing (two publishers alternating), since start."""
        with self._lock:
            return self._tracker.switches

    @property
    def source_conflicts(self) -> int:
        """Valid messages that showed a second source on their key (two ids at once, or one id's ``seq`` going
        back), since start."""
        with self._lock:
            return self._tracker.evidence

    def publishers(self, key: str | None = None) -> tuple[str, ...]:
        """The publisher ids seen on ``key`` (default: this subscription's key) within PUBLISHER_FORGET_S."""
        with self._lock:
            return self._tracker.publishers(self.key if key is None else key, time.monotonic())

    def on_sample(self, sample: zenoh.Sample) -> None:
        """Zenoh callback: check the size, decode, validate and store the sample; count and log rejects; never
        raise."""
        if sample.kind != zenoh.SampleKind.PUT:
            return
        key = str(sample.key_expr)
        try:
            size, (cap, one_source) = len(sample.payload), self._rule(key)
            if size > cap:  # before any copy or parse: a flood of large payloads costs no decoding
                with self._lock:
                    self._oversized += 1
                raise MessageError("", f"payload of {size} bytes exceeds the cap of {key} ({cap} bytes); not decoded",
                                   self.msg_type.__name__)
            payload = sample.payload.to_bytes()
            message = decode(payload, self.msg_type)
            attachment = sample.attachment
            publisher = ANONYMOUS_PUBLISHER if attachment is None else attachment.to_bytes().decode(errors="replace")
        except Exception as error:  # whatever fails, the payload is dropped and Zenoh's thread lives on
            self._reject(key, error)
            return
        now = time.monotonic()
        with self._lock:
            self._latest = message
            self._by_key[key] = message
            self._received_at = now
            self._received += 1
            reports = self._track_publisher(key, publisher, message.seq, now, hash(payload)) if one_source else []
        for report in reports:
            self._log.warning("%s", report)
        if self._on_message is not None:
            self._on_message(message)

    def _rule(self, key: str) -> tuple[int, bool]:
        rule = self._caps.get(key)
        if rule is None:
            rule = self._caps[key] = (payload_cap(key), single_source(key))
        return rule

    def _track_publisher(self, key: str, publisher: str, seq: int, now: float, fingerprint: int) -> list[str]:
        """Note the publisher of a message on ``key`` (lock held); the log lines to write: a switch back between
        two live publishers, or evidence of a second source, each at most once per REJECT_LOG_PERIOD_S per key."""
        seen = self._tracker.observe(key, publisher, seq, now, fingerprint)
        reports = []
        if seen.evidence is not None and now - self._conflict_logged_at.get(key, -math.inf) >= REJECT_LOG_PERIOD_S:
            self._conflict_logged_at[key] = now
            reports.append(f"second source: {seen.evidence} ({self._tracker.evidence} messages showed it so far)")
        if seen.switch and now - self._switch_logged_at.get(key, -math.inf) >= REJECT_LOG_PERIOD_S:
            self._switch_logged_at[key] = now
            ids = self._tracker.publishers(key, now)
            reports.append(f"{len(ids)} publishers on {key} (ids {', '.join(sorted(ids))}): messages alternate "
                           f"between them ({self._tracker.switches} switches so far); a key of the stack has one "
                           "publisher")
        return reports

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

    Thread-safe: ``seq`` assignment and sending happen under a lock, so two threads may publish. Each sample
    carries :attr:`id` as its Zenoh attachment (see the module docstring).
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
        self._cap = payload_cap(key)
        self._seq = 0
        self._lock = threading.Lock()
        self.id = f"{session.zid()}-{secrets.token_hex(4)}"
        """This publisher's id: its session's Zenoh id and a random suffix, unique per publisher."""
        self._attachment = self.id.encode()
        encoding = zenoh.Encoding.APPLICATION_JSON.with_schema(msg_type.__name__)
        congestion = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
        self._publisher = session.declare_publisher(key, encoding=encoding, express=express,
                                                    congestion_control=congestion)

    def publish(self, *, stamp_ns: int | None = None, **fields: Any) -> M:
        """Build, validate and send a message; returns it.

        ``fields`` are the message's own fields; ``seq`` is assigned here and ``stamp_ns`` [ns]
        defaults to the node clock now (pass it for the time of a measurement).
        Raises MessageError, sending nothing, if the fields are invalid or the payload exceeds the key's cap.
        """
        with self._lock:
            stamp = self._clock_ns() if stamp_ns is None else stamp_ns
            message = self.msg_type(stamp_ns=stamp, seq=self._seq, **fields)
            payload = message.encode()
            if len(payload) > self._cap:  # its subscribers would drop it undecoded: say so here
                raise MessageError("", f"payload of {len(payload)} bytes exceeds the cap of {self.key} "
                                       f"({self._cap} bytes)", self.msg_type.__name__)
            self._publisher.put(payload, attachment=self._attachment)
            self._seq += 1
        return message
