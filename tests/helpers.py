"""Helpers shared by the tests that run nodes over Zenoh on loopback (fixtures are in conftest.py)."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import zenoh

from htmpc_stack.messages import decode
from htmpc_stack.node import Node
from htmpc_stack.zconfig import SessionConfig, peer_config

LEASE_MS = 1000
"""Liveliness lease of the test sessions: a frozen peer's tokens vanish after 1 s, not 10."""

N = TypeVar("N", bound=Node)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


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


def wait_until(condition: Callable[[], object], what: str, timeout_s: float = 10.0, *,
               retry: Callable[[], None] | None = None) -> None:
    """Poll ``condition`` until true, calling ``retry`` first each time (a put before discovery is lost)."""
    deadline = time.monotonic() + timeout_s
    while True:
        if retry is not None:
            retry()
        if condition():
            return
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.002)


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
