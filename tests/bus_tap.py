"""A test helper process: taps keys of a running stack on one host and writes what it hears to a JSON-lines file.

    python tests/bus_tap.py --profile P [--host robot] [--role recorder] --out FILE KEY [KEY ...]

Each KEY is relative to the robot's root (``plant/state/base``, ``cmd/**``, ``status/*``). Each line of FILE is
``{"t_ns": receipt [ns, wall clock], "key": ..., "msg": the payload's JSON (null if it is not JSON)}``; the first
line is ``{"ready": true}``, written once the subscribers are declared. Runs until SIGINT or SIGTERM. It exists
because a session cannot be opened from the test's own process into another network namespace (the lab's hosts).
"""

from __future__ import annotations

import argparse
import json
import queue
import signal
import sys
import threading
import time
from typing import Any

from htmpc_stack.keys import Keys
from htmpc_stack.profile import load_profile
from htmpc_stack.zconfig import open_session


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", required=True)
    parser.add_argument("--host", default=None)
    parser.add_argument("--role", default="recorder", help="its certificate when security is on (recorder)")
    parser.add_argument("--out", required=True)
    parser.add_argument("keys", nargs="+")
    args = parser.parse_args(argv)
    profile = load_profile(args.profile)
    root = Keys(profile.robot).root
    lines: queue.SimpleQueue[str] = queue.SimpleQueue()
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())

    def on_sample(sample: Any) -> None:
        received = time.time_ns()
        try:
            msg = json.loads(sample.payload.to_bytes())
        except ValueError:
            msg = None
        lines.put(json.dumps({"t_ns": received, "key": str(sample.key_expr).removeprefix(f"{root}/"), "msg": msg}))

    session = open_session(profile.tool_session(args.host, role=args.role))
    subscribers = [session.declare_subscriber(f"{root}/{key}", on_sample) for key in args.keys]
    with open(args.out, "w") as out:
        out.write(json.dumps({"ready": True}) + "\n")
        out.flush()
        while not stop.wait(0.1):
            _drain(lines, out)
        _drain(lines, out)
    for subscriber in subscribers:
        subscriber.undeclare()
    session.close()
    return 0


def _drain(lines: queue.SimpleQueue[str], out: Any) -> None:
    while True:
        try:
            out.write(lines.get_nowait() + "\n")
        except queue.Empty:
            break
    out.flush()


if __name__ == "__main__":
    sys.exit(main())
