"""The discovery router of the stack: a Zenoh router on the profile's loopback endpoint.

Run by the supervisor first; nodes are peers that connect to it. It declares the liveliness token
``@alive/router`` so that the next group can be gated on it.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading

import zenoh

from htmpc_stack.keys import Keys
from htmpc_stack.launch import configure_logging
from htmpc_stack.profile import ProfileError, load_profile
from htmpc_stack.zconfig import open_session

log = logging.getLogger(__name__)

CLOSE_TIMEOUT_S = 5.0
"""Time the router's session gets to close once told to stop; then the process exits regardless [s]. (Seen once
under load in CI: the router, told to stop with every peer closing at once, was still there 20 s later.)"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Zenoh discovery router of the stack (loopback only).")
    parser.add_argument("--profile", required=True, help="profile YAML file")
    parser.add_argument("--name", default="router", help="process name (router)")
    parser.add_argument("--log-level", default="info")
    parser.add_argument("--check", action="store_true", help="check the profile and exit (0: valid)")
    args = parser.parse_args(argv)
    if not args.check:
        configure_logging(args.name, args.log_level)
    try:
        profile = load_profile(args.profile)
    except ProfileError as exc:
        print(f"router: configuration error: {exc}", file=sys.stderr)
        return 2
    if args.check:
        return 0
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    try:
        session = open_session(profile.router_session())
    except zenoh.ZError as exc:
        print(f"router: cannot listen on {profile.router}: {exc}", file=sys.stderr)
        return 1
    token = session.liveliness().declare_token(Keys(profile.robot).own_alive(args.name))
    log.info("router listening on %s", profile.router)
    while not stop.wait(1.0):  # a timed wait: the signal handler's event is seen within a second in any case
        pass
    log.info("router stopping")
    watchdog = threading.Timer(CLOSE_TIMEOUT_S, _exit_now)
    watchdog.daemon = True
    watchdog.start()
    token.undeclare()
    session.close()
    watchdog.cancel()
    log.info("router stopped")
    return 0


def _exit_now() -> None:
    """The session did not close in time: leave without it (the peers find the router gone by their lease)."""
    log.error("router: the session did not close within %.0f s; exiting without it", CLOSE_TIMEOUT_S)
    logging.shutdown()
    os._exit(1)


if __name__ == "__main__":
    sys.exit(main())
