"""Helpers shared by the tests that run nodes over Zenoh on loopback (fixtures are in conftest.py)."""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import zenoh

from htmpc.params import Q_HOME
from htmpc_stack.keys import Keys
from htmpc_stack.messages import ArmJointState, BaseOdometry, BasePose, TaskWindow, decode
from htmpc_stack.node import Node
from htmpc_stack.zconfig import SessionConfig, peer_config

LEASE_MS = 1000
"""Liveliness lease of the test sessions: a frozen peer's tokens vanish after 1 s, not 10."""

N = TypeVar("N", bound=Node)
T = TypeVar("T")
KEYS = Keys("mm1")
ARM_HOME = tuple(float(q) for q in Q_HOME[3:])
"""The UR10's home joint positions [rad]."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def free_ports(n: int) -> list[int]:
    """``n`` different TCP ports on 127.0.0.1 that were free a moment ago (held together while picked)."""
    probes = [socket.socket() for _ in range(n)]
    try:
        for probe in probes:
            probe.bind(("127.0.0.1", 0))
        return [int(probe.getsockname()[1]) for probe in probes]
    finally:
        for probe in probes:
            probe.close()


@contextmanager
def collecting(session: zenoh.Session, key: str, msg_type: type) -> Iterator[list[Any]]:
    """The messages of ``msg_type`` on ``key``, decoded as they arrive (on Zenoh's thread)."""
    messages: list[Any] = []
    subscriber = session.declare_subscriber(key, lambda s: messages.append(decode(s.payload.to_bytes(), msg_type)))
    try:
        yield messages
    finally:
        subscriber.undeclare()


def fast_peer(router: str) -> SessionConfig:
    """A peer of ``router`` that opens without waiting for discovery (scouting delay 0)."""
    return peer_config([router], lease_ms=LEASE_MS, scouting_delay_ms=0)


def wait_until(condition: Callable[[], T], what: str, timeout_s: float = 10.0, *,
               retry: Callable[[], None] | None = None, failed: Callable[[], object] | None = None,
               period_s: float = 0.002) -> T:
    """Poll ``condition`` every ``period_s`` [s] until it is true and return its value; fail after ``timeout_s``
    [s], or at once when ``failed()`` is true (its value, e.g. a process's output, is quoted). ``retry`` runs
    before each poll (a put before discovery is lost)."""
    deadline = time.monotonic() + timeout_s
    while True:
        if retry is not None:
            retry()
        value = condition()
        if value:
            return value
        if failed is not None and (why := failed()):
            raise AssertionError(f"waiting for {what}: failed:\n{why}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(period_s)


@contextmanager
def running(node: N) -> Iterator[N]:
    """Run ``node`` on a thread; stop it and re-raise its failure on exit."""
    errors: list[BaseException] = []

    def target() -> None:
        try:
            node.run(handle_signals=False)
        except BaseException as error:
            errors.append(error)

    thread = threading.Thread(target=target, name=node.config.name)
    thread.start()
    try:
        yield node
    finally:
        node.stop()
        thread.join(timeout=5.0)
        assert not thread.is_alive(), f"{node.config.name} did not stop"
    if errors:
        raise errors[0]


class Inbox:
    """Decoded messages of one key with their arrival times [s, monotonic], from Zenoh's thread."""

    def __init__(self, session: zenoh.Session, key: str, msg_type: type) -> None:
        self.items: list[tuple[float, object]] = []
        self._type = msg_type
        self._subscriber = session.declare_subscriber(key, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self.items.append((time.monotonic(), decode(sample.payload.to_bytes(), self._type)))

    def messages(self, since: float = -math.inf) -> list:
        return [message for t, message in list(self.items) if t >= since]

    def last(self) -> object | None:
        return self.items[-1][1] if self.items else None

    def close(self) -> None:
        self._subscriber.undeclare()


class ScriptedState:
    """Publishes the base pose, arm joints and odometry at 100 Hz until paused, and ``window`` (an encoded
    TaskWindow, sent as it is, or a TaskWindow, sent stamped now) if set, as the planner does; set the fields
    to move."""

    def __init__(self, session: zenoh.Session) -> None:
        self.pose = (0.0, 0.0, 0.0)
        self.q = ARM_HOME
        self.twist = (0.0, 0.0, 0.0)
        self.window: bytes | TaskWindow | None = None
        self.paused = threading.Event()
        self._session = session
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="scripted-state")

    def __enter__(self) -> ScriptedState:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        seq = 0
        while not self._stop.wait(0.01):
            if self.paused.is_set():
                continue
            stamp = time.time_ns()
            x, y, yaw = self.pose
            vx, vy, wz = self.twist
            self._session.put(KEYS.state_base_pose, BasePose(stamp_ns=stamp, seq=seq, x=x, y=y, yaw=yaw).encode())
            self._session.put(KEYS.state_arm_joints,
                              ArmJointState(stamp_ns=stamp, seq=seq, q=self.q, qd=(0.0,) * 6).encode())
            self._session.put(KEYS.state_base_odom, BaseOdometry(stamp_ns=stamp, seq=seq, vx=vx, vy=vy, wz=wz,
                                                                 x=None, y=None, yaw=None).encode())
            window = self.window
            if window is not None and seq % 10 == 0:
                if isinstance(window, TaskWindow):  # as the planner publishes it: stamped now
                    window = TaskWindow(stamp_ns=stamp, seq=seq, l_o=window.l_o, tasks=window.tasks).encode()
                self._session.put(KEYS.plan_tasks, window)
            seq += 1


class FakeBytes:
    """What the bus layer reads of a Zenoh payload or attachment."""

    def __init__(self, data: bytes) -> None:
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data

    def __len__(self) -> int:
        return len(self._data)


class FakeSample:
    """What :meth:`htmpc_stack.node.Latest.on_sample` and the recorder read of a Zenoh sample: a put on ``key``
    with ``payload``, from ``publisher`` (its id as the attachment) or without one."""

    kind = zenoh.SampleKind.PUT

    def __init__(self, key: str, payload: bytes, publisher: str | None = None) -> None:
        self.key_expr = key
        self.payload = FakeBytes(payload)
        self.attachment = None if publisher is None else FakeBytes(publisher.encode())
