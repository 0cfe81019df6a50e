"""A test helper process: a hostile session on a machine of the lab, trying to join the bus and to command the robot.

    python tests/hostile_session.py --endpoint tls/10.21.0.1:7447 --declared 10.21.0.1 \\
        [--ca ca.pem [--cert operator.pem --key operator.key]] [--duration 3] [--put KEY ...]

It opens a client session (through :mod:`htmpc_stack.zconfig`, as every session here) to ``--endpoint`` with the
credentials given (none; a CA alone: TLS without a certificate of its own; a certificate and its key), and if it
connects, puts forged messages on each ``--put`` key (relative to the robot's root) at 50 Hz for ``--duration``
seconds: valid, fresh-stamped, each with a ``seq`` from :data:`FORGED_SEQ` on, so that a tap can tell them from the
stack's own. The forged values would move the robot (a twist, joint velocities, a base pose 3 m off, a task window
3 m away). Prints one JSON line: ``{"connected": bool, "error": str | null, "sent": {key: count}}``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import zenoh

from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    ArmJointVelocityCommand,
    BasePose,
    BaseTwistCommand,
    Message,
    Task,
    TaskReference,
    TaskWindow,
    TrackedBody,
)
from htmpc_stack.zconfig import TlsFiles, client_config, open_session

FORGED_SEQ = 900_000_000
"""The first ``seq`` of the forged messages (the stack's own publishers count from 0)."""


def forged(key: str, seq: int) -> Message:
    """A valid, fresh message for ``key`` that would move the robot if it were obeyed."""
    stamp = time.time_ns()
    if key == "cmd/arm/joint_velocity":
        return ArmJointVelocityCommand(stamp_ns=stamp, seq=seq, qd=(0.3,) * 6)
    if key == "cmd/base/twist":
        return BaseTwistCommand(stamp_ns=stamp, seq=seq, vx=0.3, vy=0.0, wz=0.0)
    if key == "state/base/pose":
        return BasePose(stamp_ns=stamp, seq=seq, x=3.0, y=3.0, yaw=0.0)
    if key.startswith("mocap/bodies/"):
        name = key.rpartition("/")[2]
        return TrackedBody(stamp_ns=stamp, seq=seq, name=name, position=(3.0, 3.0, 1.0),
                           quaternion=(0.0, 0.0, 0.0, 1.0))
    if key == "plan/tasks":
        task = Task(id="forged", kind="base", reference=TaskReference.waypoint((3.0, 3.0)), tolerance_m=0.05,
                    hold_s=60.0)
        return TaskWindow(stamp_ns=stamp, seq=seq, l_o=0, tasks=(task,))
    raise SystemExit(f"hostile_session: no forged message for {key!r}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--endpoint", required=True)
    parser.add_argument("--declared", action="append", default=[], help="a declared host (the lab's addresses)")
    parser.add_argument("--ca", type=Path, default=None)
    parser.add_argument("--cert", type=Path, default=None)
    parser.add_argument("--key", type=Path, default=None)
    parser.add_argument("--robot", default="mm1")
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--put", action="append", default=[])
    args = parser.parse_args(argv)
    tls = None if args.ca is None else TlsFiles(args.ca, args.cert, args.key)
    config = client_config((args.endpoint,), lease_ms=1000, declared_hosts=args.declared, tls=tls)
    try:
        session = open_session(config)
    except zenoh.ZError as exc:
        print(json.dumps({"connected": False, "error": str(exc), "sent": {}}), flush=True)
        return 0
    root = Keys(args.robot).root
    publishers = {key: session.declare_publisher(f"{root}/{key}") for key in args.put}
    sent = dict.fromkeys(args.put, 0)
    deadline = time.monotonic() + args.duration
    seq = FORGED_SEQ
    while time.monotonic() < deadline:
        for key, publisher in publishers.items():
            publisher.put(forged(key, seq).encode())
            sent[key] += 1
        seq += 1
        time.sleep(0.02)
    for publisher in publishers.values():
        publisher.undeclare()
    session.close()
    print(json.dumps({"connected": True, "error": None, "sent": sent}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
