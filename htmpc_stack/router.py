"""The router of the stack: a Zenoh router on the profile's endpoints.

Run by the supervisor first. On one machine with an open bus it listens on the profile's loopback endpoint and
the nodes are peers that connect to it. With ``hosts:`` there is one per machine (the process its host lists):
it listens on its host's endpoints (loopback for the host's own processes, which are its clients; the LAN
address where the other machines' routers connect) and connects to the routers its host's ``connect`` names.
With ``security:`` it authenticates every link with its certificate (``router-<host>``) and enforces the access
control rules of :mod:`htmpc_stack.security.acl`. It declares the liveliness token ``@alive/<name>`` so that the
next group can be gated on it.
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
from stackbase.errors import ConfigError

log = logging.getLogger(__name__)

CLOSE_TIMEOUT_S = 5.0
"""Time the router's session gets to close once told to stop; then the process exits regardless [s]. (Seen once
under load in CI: the router, told to stop with every peer closing at once, was still there 20 s later.)"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Zenoh router of the stack (its host's endpoints in the profile).")
    parser.add_argument("--profile", required=True, help="profile YAML file")
    parser.add_argument("--name", default="router", help="process name (router)")
    parser.add_argument("--log-level", default="info")
    parser.add_argument("--check", action="store_true", help="check the profile and exit (0: valid)")
    args = parser.parse_args(argv)
    if not args.check:
        configure_logging(args.name, args.log_level)
    try:
        profile = load_profile(args.profile)
        config = profile.router_session(args.name)
    except (ProfileError, ConfigError) as exc:
        print(f"{args.name}: configuration error: {exc}", file=sys.stderr)
        return 2
    if args.check:
        return 0
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    listen = ", ".join(config.listen)
    try:
        session = open_session(config)
    except zenoh.ZError as exc:
        print(f"{args.name}: cannot listen on {listen}: {exc}", file=sys.stderr)
        return 1
    except ConfigError as exc:  # a certificate file missing
        print(f"{args.name}: configuration error: {exc}", file=sys.stderr)
        return 2
    token = session.liveliness().declare_token(Keys(profile.robot).own_alive(args.name))
    log.info("router listening on %s%s%s", listen, f", connecting to {', '.join(config.connect)}" if config.connect
             else "", "; TLS with mutual authentication, access control on" if config.tls else "")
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
