"""The operator's side of the bus: a session on a running stack, and one message sent once someone listens."""

from __future__ import annotations

import sys
import time
from typing import Any

from htmpc_stack.messages import Message
from htmpc_stack.profile import Profile
from stackbase.errors import ConfigError

MATCH_POLL_S = 0.05
"""How often :func:`send` looks for a subscriber [s]."""
SEND_LINGER_S = 0.2
"""How long a publisher stays after its put, so that the sample leaves before it goes [s]."""


def _matching(publisher: Any) -> bool:
    """Whether a subscriber matches ``publisher`` (zenoh 1.10 returns a MatchingStatus, its stub says bool)."""
    status = publisher.matching_status
    return bool(getattr(status, "matching", status))


def send(session: Any, key: str, message: Message, what: str, timeout_s: float, *, listener: str = "planner") -> bool:
    """Publish ``message`` on ``key`` once a subscriber (the ``listener``) matches; False if none did in time."""
    publisher = session.declare_publisher(key)
    try:
        deadline = time.monotonic() + timeout_s
        while not _matching(publisher):
            if time.monotonic() > deadline:
                print(f"htmpc-stack: no {listener} listens on {key} (is the stack up?); {what} not sent",
                      file=sys.stderr)
                return False
            time.sleep(MATCH_POLL_S)
        publisher.put(message.encode())
        time.sleep(SEND_LINGER_S)
        return True
    finally:
        publisher.undeclare()


def operator_session(profile: Profile, host: str | None) -> Any:
    """The operator's session on ``host`` (None: the one machine): a client of its router in client mode, with the
    operator's certificate when security is on. ConfigError if its router does not answer."""
    import zenoh  # noqa: PLC0415

    from htmpc_stack.zconfig import open_session  # noqa: PLC0415

    config = profile.tool_session(host)
    try:
        return open_session(config)
    except zenoh.ZError as exc:
        raise ConfigError(f"cannot reach the stack's router at {', '.join(config.connect)} (is the stack up on this "
                          f"machine?): {exc}") from exc


def send_once(profile: Profile, key: str, message: Message, what: str, timeout_s: float, *,
              listener: str = "planner", host: str | None = None) -> bool:
    """Open an operator session on ``profile``'s stack (on ``host``), :func:`send` ``message``, close it."""
    session = operator_session(profile, profile.check_host(host))
    try:
        return send(session, key, message, what, timeout_s, listener=listener)
    finally:
        session.close()
