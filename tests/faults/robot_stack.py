"""The simulated robot without controller and planner (router, simplant, both drivers) as a real stack
started by ``htmpc-stack up``, an observer session on its bus, and the plant's truth; items 7 and 8."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import zenoh
from helpers import fast_peer, free_port

from htmpc_stack.keys import Keys
from htmpc_stack.messages import ArmJointState, decode
from htmpc_stack.profile import derive_profile
from htmpc_stack.zconfig import open_session

from .stack import SIM_PROFILE, Cli, assert_none_left, run_pids

KEYS = Keys("mm1")
NODES = ("router", "simplant", "ur10", "ridgeback")


class ArmTruth:
    """The plant's arm states (``plant/state/arm``) as they arrive, from Zenoh's thread."""

    def __init__(self, session: zenoh.Session) -> None:
        self._lock = threading.Lock()
        self._states: list[tuple[float, ArmJointState]] = []
        self._subscriber = session.declare_subscriber(KEYS.plant_state_arm, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        state = decode(sample.payload.to_bytes(), ArmJointState)
        with self._lock:
            self._states.append((time.monotonic(), state))

    def since(self, at_s: float) -> list[ArmJointState]:
        with self._lock:
            return [state for t, state in self._states if t >= at_s]

    def last(self) -> ArmJointState | None:
        with self._lock:
            return self._states[-1][1] if self._states else None


@dataclass
class RobotStack:
    router: str
    observer: zenoh.Session
    logs: Path
    arm: ArmTruth

    def log(self, name: str) -> str:
        return (self.logs / f"{name}.log").read_text(errors="replace")


@contextmanager
def robot_stack(tmp_path: Path) -> Iterator[RobotStack]:
    """Start the plant and the drivers of the sim profile with ``htmpc-stack up``; stop them on exit (SIGINT)
    and check that no process of the stack is left."""
    profile = derive_profile(SIM_PROFILE, tmp_path / "robot.yaml", router=f"tcp/127.0.0.1:{free_port()}",
                             drop=("htmpc", "planner", "mocap"))
    logs = tmp_path / "logs"
    up = Cli(tmp_path, "up", "up", "--profile", str(profile.path), "--log-dir", str(logs))
    pids: dict[str, int] = {}
    observer: zenoh.Session | None = None
    try:
        up.wait_output("stack up", timeout_s=180)
        pids = run_pids(logs, NODES)
        observer = open_session(fast_peer(profile.router))
        arm = ArmTruth(observer)
        deadline = time.monotonic() + 30
        while arm.last() is None:
            assert time.monotonic() < deadline, "no plant state"
            time.sleep(0.05)
        yield RobotStack(profile.router, observer, logs, arm)
    finally:
        if observer is not None:
            observer.close()
        if up.popen.poll() is None:
            os.kill(up.pid, signal.SIGINT)
            up.wait(60)
        up.close()
        assert_none_left(pids.values())
