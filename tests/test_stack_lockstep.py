"""The whole stack in lockstep (profiles/lockstep.yaml) as real processes: deterministic end to end.

The controller drives simulated time; the plant, drivers, motion capture and planner follow it. Two runs of
the same mission must give the same commands, bit for bit, at the same simulated instants, and finish at the
same simulated time, however the machine's load delays each process in wall time.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from helpers import free_port

from htmpc_stack.keys import Keys
from htmpc_stack.messages import ArmJointState, ArmJointVelocityCommand, MessageError, PlanProgress, decode
from htmpc_stack.profile import derive_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.supervisor import Supervisor
from stack_cli.monitor import MissionMonitor, MissionSummary

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parent.parent
SHORT_MISSION = Path(__file__).parent / "fixtures" / "short_mission.yaml"


@dataclass
class Run:
    """What one lockstep run put on the bus, keyed by simulated time [ns]."""

    commands: dict[int, tuple[tuple[float, ...], int]] = field(default_factory=dict)
    """Arm command (qd, source stamp) by stamp."""
    plant_q: dict[int, tuple[float, ...]] = field(default_factory=dict)
    """The plant's true arm joint positions by stamp."""
    done_ns: int | None = None
    """Stamp of the first progress message reporting the mission done."""
    summary: MissionSummary | None = None


def run_mission(tmp_path: Path, tag: str) -> Run:
    profile = derive_profile(packaged_profile("lockstep"), tmp_path / f"{tag}.yaml",
                             router=f"tcp/127.0.0.1:{free_port()}",
                             settings={"planner": {"mission": str(SHORT_MISSION)}})
    subs: list = []

    class ObservedSupervisor(Supervisor):
        """Subscribes the test as soon as its session is up (after the router, before any node): on a loaded
        machine a subscription declared after start() may miss the first instants, served at once."""

        def _open_session(self) -> None:
            super()._open_session()
            session = self._session
            if not subs and session is not None:
                subs.extend([session.declare_subscriber(keys.cmd_arm_joint_velocity, on_command),
                             session.declare_subscriber(keys.plant_state_arm, on_plant),
                             session.declare_subscriber(keys.plan_progress, on_progress)])

    supervisor = ObservedSupervisor(profile, tmp_path / f"logs-{tag}", startup_timeout_s=240)
    keys = Keys(profile.robot)
    run = Run()
    lock = threading.Lock()

    def on_command(sample) -> None:
        try:
            msg = decode(bytes(sample.payload), ArmJointVelocityCommand)
        except MessageError:
            return
        with lock:
            run.commands.setdefault(msg.stamp_ns, (msg.qd, msg.source_stamp_ns))

    def on_plant(sample) -> None:
        msg = decode(bytes(sample.payload), ArmJointState)
        with lock:
            run.plant_q.setdefault(msg.stamp_ns, msg.q)

    def on_progress(sample) -> None:
        msg = decode(bytes(sample.payload), PlanProgress)
        with lock:
            if msg.done and run.done_ns is None:
                run.done_ns = msg.stamp_ns

    supervisor.start()
    try:
        monitor = MissionMonitor(supervisor)
        try:
            assert supervisor.run_until(lambda: monitor.done, timeout_s=240), (monitor.summary(), supervisor.reports)
            run.summary = monitor.summary()
        finally:
            monitor.close()
            for sub in subs:
                sub.undeclare()
    finally:
        supervisor.stop()
    assert supervisor.failure is None, supervisor.reports
    return run


def test_two_lockstep_runs_are_identical(tmp_path):
    first, second = run_mission(tmp_path, "first"), run_mission(tmp_path, "second")
    assert first.summary is not None and first.summary.tasks_done == first.summary.tasks_total == 2
    assert first.done_ns is not None and first.done_ns == second.done_ns
    assert first.summary.mission_time_s == second.summary.mission_time_s
    # Every instant up to the end of the mission: one command, the same in both runs.
    instants = sorted(stamp for stamp in first.commands if stamp <= first.done_ns)
    assert len(instants) > 100 and instants == sorted(s for s in second.commands if s <= first.done_ns)
    assert all(b - a == 10_000_000 for a, b in zip(instants, instants[1:], strict=False))  # one per 10 ms
    assert [first.commands[s] for s in instants] == [second.commands[s] for s in instants]
    assert any(max(map(abs, first.commands[s][0])) > 0.01 for s in instants)  # the arm did move
    common = sorted(set(first.plant_q) & set(second.plant_q))
    assert len(common) > 100
    assert [first.plant_q[s] for s in common] == [second.plant_q[s] for s in common]
