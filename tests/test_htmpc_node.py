"""The controller node: its logic driven deterministically (scripted inputs, a fake clock), its two engines,
and a few real-time checks of the process over Zenoh (``realtime`` marker)."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from helpers import ARM_HOME, LEASE_MS, Inbox, ScriptedState, fast_peer, running, wait_until

from htmpc.config import HTMPCConfig
from htmpc.controller import HTMPC
from htmpc.errors import ConfigError, InputError
from htmpc.model import RobotModel
from htmpc.node.config import HTMPCNodeConfig
from htmpc.node.control_thread import RealTimeControl
from htmpc.node.convert import command_fields, state_vector, tasks_from_window
from htmpc.node.lockstep_control import LockstepControl
from htmpc.node.logic import ControlInputs, ControlLogic, StatusReport, VelocityCommand
from htmpc.node.process import HTMPCNode, build_controller
from htmpc.params import RobotLimits
from htmpc.references import ConstantReference, PiecewiseLinearReference
from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    ArmJointState,
    ArmJointVelocityCommand,
    BaseOdometry,
    BasePose,
    BaseTwistCommand,
    ControllerStatus,
    NodeStatus,
    Task,
    TaskReference,
    TaskWindow,
)
from htmpc_stack.profile import load_profile, node_config
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.runtime import FakeClock, Input, InstantGate, Now
from htmpc_stack.zconfig import peer_config
from mm_description.frames import body_twist_to_world_rates

KEYS = Keys("mm1")
REPO = Path(__file__).resolve().parents[1]
ROBOT = RobotModel()
TICK_S = 0.01
"""The command loop's period at the default 100 Hz [s]."""


@pytest.fixture(scope="module")
def controller() -> HTMPC:
    """The node's controller, built once (its compiled functions are cached on disk)."""
    return build_controller(HTMPCNodeConfig(session=peer_config()))


# --- scripted inputs -------------------------------------------------------------------------------
def ee_up_tasks(pose: tuple[float, float, float], lift_m: float = 0.1, base_x_m: float = 1.0) -> tuple[Task, ...]:
    """EE 0.1 m above where it is at ``pose`` (level 1); base to world x + 1 m (level 2)."""
    ee = ROBOT.ee_position(np.array([*pose, *ARM_HOME])) + np.array([0.0, 0.0, lift_m])
    return (Task(id="ee_up", kind="ee", reference=TaskReference.waypoint(ee), tolerance_m=0.02, hold_s=1.0),
            Task(id="base_x", kind="base", reference=TaskReference.waypoint((pose[0] + base_x_m, pose[1])),
                 tolerance_m=0.1, hold_s=0.0))


def task_window(tasks: tuple[Task, ...], l_o: int = 0, stamp_ns: int = 0) -> TaskWindow:
    return TaskWindow(stamp_ns=stamp_ns, seq=0, l_o=l_o, tasks=tasks)


class Script:
    """The robot's state and the planner's window as the logic sees them at the fake clock's time: every input
    arrived at the current instant, unless the stream is paused (then the inputs age)."""

    def __init__(self, clock: FakeClock) -> None:
        self.clock = clock
        self.pose = (0.0, 0.0, 0.0)
        self.q = ARM_HOME
        self.twist = (0.0, 0.0, 0.0)
        self.window: TaskWindow | None = None
        self.paused_at: float | None = None
        self._frozen: ControlInputs | None = None
        self._count = 0
        self.device_faults: dict[str, str] = {}
        self.conflict: str | None = None  # the bus layer's evidence of a second source on an input
        self.resumes = 0  # the operator's resumes

    def pause(self) -> None:
        self._frozen = self.inputs()
        self.paused_at = self.clock.monotonic_s()

    def resume(self) -> None:
        self.paused_at, self._frozen = None, None

    def current_window(self) -> TaskWindow | None:
        """The window as the planner publishes it: stamped now (its content is what the test set)."""
        if self.window is None or self.window.stamp_ns != 0:
            return self.window
        return TaskWindow(stamp_ns=self.clock.wall_ns(), seq=self.window.seq, l_o=self.window.l_o,
                          tasks=self.window.tasks)

    def inputs(self) -> ControlInputs:
        if self._frozen is not None and self.paused_at is not None:
            age = self.clock.monotonic_s() - self.paused_at
            f = self._frozen
            return ControlInputs(Input(f.pose.message, age, self._count), Input(f.arm.message, age, self._count),
                                 Input(f.odom.message, age, self._count), self.current_window())
        self._count += 1
        stamp, seq = self.clock.wall_ns(), self._count
        x, y, yaw = self.pose
        vx, vy, wz = self.twist
        return ControlInputs(
            Input(BasePose(stamp_ns=stamp, seq=seq, x=x, y=y, yaw=yaw), 0.0, seq),
            Input(ArmJointState(stamp_ns=stamp, seq=seq, q=self.q, qd=(0.0,) * 6), 0.0, seq),
            Input(BaseOdometry(stamp_ns=stamp, seq=seq, vx=vx, vy=vy, wz=wz, x=None, y=None, yaw=None), 0.0, seq),
            self.current_window(), dict(self.device_faults), self.conflict, self.resumes)


class Run:
    """Drives the logic as the real-time engine does, on the fake clock: a command every tick, then every
    ``rate_hz / control_rate_hz`` ticks a control step (solving in no time). Records what it would publish."""

    def __init__(self, logic: ControlLogic, script: Script) -> None:
        self.logic, self.script, self.clock = logic, script, script.clock
        self.commands: list[tuple[int, VelocityCommand]] = []  # (stamp [ns], command)
        self.statuses: list[tuple[int, StatusReport]] = []
        self._ticks = 0

    def for_s(self, seconds: float) -> Run:
        for _ in range(round(seconds / TICK_S)):
            now = Now.of(self.clock)
            command = self.logic.tick(self.script.inputs(), now)
            if command is not None:
                self.commands.append((now.stamp_ns, command))
            if self._ticks % self.logic.config.instants_per_control_step == 0:
                output = self.logic.control_step(self.script.inputs(), now.stamp_ns)
                if output.command is not None:
                    self.commands.append((now.stamp_ns, output.command))
                self.statuses.append((now.stamp_ns, output.status))
            self._ticks += 1
            self.clock.advance(TICK_S)
        return self

    def since(self, stamp_ns: int) -> list[VelocityCommand]:
        return [c for t, c in self.commands if t >= stamp_ns]

    @property
    def last_status(self) -> StatusReport:
        return self.statuses[-1][1]


def make_run(controller: HTMPC, **settings: object) -> Run:
    clock = FakeClock()
    config = HTMPCNodeConfig(session=peer_config(), **settings)  # type: ignore[arg-type]
    return Run(ControlLogic(controller, config.control_settings(), epoch_ns=clock.wall_ns()), Script(clock))


def moving(command: VelocityCommand) -> bool:
    return any(command.qd) or any(command.twist)


def is_zero(twist: BaseTwistCommand) -> bool:
    return twist.vx == twist.vy == twist.wz == 0.0


def stopped_last(arms: Inbox, twists: Inbox) -> bool:
    """The last commands published (highest seq: arrival order may differ across routes) are zero."""
    arm, twist = (max(inbox.messages(), key=lambda m: m.seq, default=None) for inbox in (arms, twists))
    return arm is not None and twist is not None and not any(arm.qd) and is_zero(twist)


# --- pure conversions ------------------------------------------------------------------------------
LIBRARY_IMPORTS = """
import importlib, pkgutil, sys, htmpc
names = [m.name for m in pkgutil.walk_packages(htmpc.__path__, "htmpc.") if not m.name.startswith("htmpc.node")]
for name in names:
    importlib.import_module(name)
print(len(names), sorted(m for m in ("zenoh", "htmpc_stack", "mujoco") if m in sys.modules))
"""


def test_the_library_core_imports_no_bus() -> None:
    """Only the controller process (the package htmpc.node) may reach the bus."""
    out = subprocess.run([sys.executable, "-c", LIBRARY_IMPORTS], cwd=REPO, capture_output=True, text=True, check=True)
    count, loaded = out.stdout.split(" ", 1)
    assert int(count) > 10 and loaded.strip() == "[]"


def test_base_frames_and_the_state_vector() -> None:
    pose = BasePose(stamp_ns=0, seq=0, x=1.0, y=-2.0, yaw=math.pi / 2 + 2 * math.pi)
    arm = ArmJointState(stamp_ns=0, seq=0, q=ARM_HOME, qd=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6))
    odom = BaseOdometry(stamp_ns=0, seq=0, vx=0.2, vy=0.0, wz=0.3, x=None, y=None, yaw=None)
    x = state_vector(pose, arm, odom)
    np.testing.assert_allclose(x[:3], [1.0, -2.0, math.pi / 2])  # yaw wrapped to [-π, π)
    np.testing.assert_allclose(x[3:9], ARM_HOME)
    np.testing.assert_allclose(x[9:12], [0.0, 0.2, 0.3], atol=1e-12)  # forward at yaw π/2 is world +y
    np.testing.assert_allclose(x[12:], arm.qd)
    qd, twist = command_fields(np.array([0.3, 0.0, 0.1, 1, 2, 3, 4, 5, 6]), math.pi / 2)
    assert qd == (1, 2, 3, 4, 5, 6) and twist == pytest.approx((0.0, -0.3, 0.1))


def test_task_window_becomes_controller_tasks() -> None:
    epoch_ns = 1_700_000_000_000_000_000
    line = TaskReference(start_ns=epoch_ns + 2_000_000_000, t_s=(0.0, 4.0), points=((0.0, 0.0), (2.0, 0.0)))
    message = TaskWindow(stamp_ns=0, seq=0, l_o=3, tasks=(
        Task(id="ee1", kind="ee", reference=TaskReference.waypoint((0.0, 2.0, 0.8)), tolerance_m=0.02, hold_s=1.0),
        Task(id="base2", kind="base", reference=line, tolerance_m=0.8, hold_s=0.0),
    ))
    ee, base = tasks_from_window(message, epoch_ns, RobotLimits())
    assert (ee.kind, ee.name, base.kind, base.name) == ("ee", "ee1", "base", "base2")
    assert isinstance(ee.reference, ConstantReference) and isinstance(base.reference, PiecewiseLinearReference)
    np.testing.assert_allclose(ee.reference.at(123.0), [0.0, 2.0, 0.8])
    # Controller time counts from the epoch: the line starts at 2 s and takes 4 s.
    np.testing.assert_allclose(base.reference.sample(np.array([0.0, 2.0, 4.0, 6.0, 9.0])),
                               [[0, 0], [0, 0], [1, 0], [2, 0], [2, 0]])
    far = Task(id="far", kind="base", reference=TaskReference.waypoint((50.0, 0.0)), tolerance_m=0.1, hold_s=0.0)
    with pytest.raises(InputError, match="far.*outside the reachable box"):
        tasks_from_window(TaskWindow(stamp_ns=0, seq=0, l_o=0, tasks=(far,)), epoch_ns, RobotLimits())
    reachable = Task(id="reach", kind="ee", reference=TaskReference.waypoint((11.0, 0.0, 0.8)), tolerance_m=0.1,
                     hold_s=0)
    assert tasks_from_window(TaskWindow(stamp_ns=0, seq=0, l_o=0, tasks=(reachable,)), epoch_ns, RobotLimits())


def test_settings_have_defaults_and_are_checked() -> None:
    profile = load_profile(packaged_profile("sim"))
    config = node_config(profile, "htmpc", HTMPCNodeConfig, prepare=[["ee"], ["base", "ee"]])
    assert config.prepare == (("ee",), ("base", "ee"))
    assert config.controller_config().limits.v_max[0:2].tolist() == [config.base_speed_limit_m_s] * 2
    defaults = HTMPCNodeConfig(session=peer_config())
    assert defaults.controller_config().qp == HTMPCConfig().qp
    chosen = HTMPCNodeConfig(session=peer_config(), qp_backend="clarabel").controller_config().qp
    assert (chosen.backend, chosen.condense) == ("clarabel", False)
    assert (defaults.name, defaults.rate_hz, defaults.control_rate_hz) == ("htmpc", 100.0, 10.0)
    for bad, match in [({"control_rate_hz": 0.0}, "control_rate_hz"), ({"control_rate_hz": 200.0}, "exceeds"),
                       ({"plan_timeout_s": 0.05}, "control period"), ({"prepare": [["ee", "arm"]]}, "prepare"),
                       ({"base_speed_limit_m_s": -0.5}, "base_speed_limit_m_s"), ({"lockstep": "false"}, "lockstep"),
                       ({"realtime_priority": 1.5}, "realtime_priority"), ({"velocity_state": "fast"}, "commanded"),
                       ({"qp_backend": "osqp"}, "qp_backend 'osqp': expected one of 'clarabel'")]:
        with pytest.raises(ConfigError, match=match):
            HTMPCNodeConfig(session=peer_config(), **bad)


# --- the logic, deterministic --------------------------------------------------------------------
def test_commands_move_toward_the_tasks_with_a_status_per_control_step(controller: HTMPC) -> None:
    run = make_run(controller)
    pose = (0.0, 0.0, math.pi / 2)  # facing world +y: world +x is the base's -y
    run.script.pose = pose
    run.script.window = task_window(ee_up_tasks(pose))
    run.for_s(1.0)
    statuses = [s for _, s in run.statuses]
    # One status per control step (10 Hz on the 100 Hz loop), every step solves the window.
    assert len(statuses) == 10 and all(s.window_ids == ("ee_up", "base_x") for s in statuses)
    assert run.last_status.fallback_count == 0 and run.last_status.deadline_misses == 0
    assert statuses[0].task_errors_m[1] == pytest.approx(1.0, abs=0.05)
    assert statuses[-1].task_errors_m[1] < statuses[0].task_errors_m[1] + 1e-9
    # A command every tick, plus each plan's first command as its solve returns.
    assert len(run.commands) == 100 + 10
    # Provenance: each solve names the newest state sample it ran on, and its plan's commands carry it.
    assert all(s.source_stamp_ns == t for t, s in run.statuses)
    assert run.commands[0][1] == VelocityCommand.zero()  # the first tick: no plan yet
    assert {c.source_stamp_ns for _, c in run.commands[1:]} == {t for t, _ in run.statuses}
    # Signs: the base drives to world +x (body -y), the EE rises.
    q = np.array([*pose, *ARM_HOME])
    jac = ROBOT.frame_jacobian(q, ROBOT.ee_frame_id)
    commands = [c for _, c in run.commands][5:60]
    for c in commands:
        v = np.array([*body_twist_to_world_rates(c.twist, pose[2]), *c.qd])
        assert (jac @ v)[2] > 0.0
    vy = np.median([c.twist[1] for c in commands])
    assert vy < -0.01 and np.median([abs(c.twist[0]) for c in commands]) < 0.5 * abs(vy)
    # Shutdown: zero, then nothing more from the plan.
    assert run.logic.close() == VelocityCommand.zero()
    assert run.logic.tick(run.script.inputs(), Now.of(run.clock)) is None


@pytest.mark.parametrize("velocity_state", ["commanded", "measured"])
def test_a_new_plan_continues_the_command_when_the_robot_lags(controller: HTMPC, velocity_state: str) -> None:
    """The scripted robot does not move at all (the extreme of a lagging velocity servo). Planned from the
    command, successive arm commands change no faster than the acceleration bound; planned from the
    measured (zero) velocity, every re-plan steps the command back by a tenth of a second of acceleration."""
    run = make_run(controller, velocity_state=velocity_state)
    run.script.window = task_window(ee_up_tasks(run.script.pose, lift_m=0.3))
    run.for_s(1.5)
    commands = [(t, c) for t, c in run.commands if t >= run.commands[0][0] + 500_000_000]  # after 0.5 s
    qd = np.array([c.qd for _, c in commands])
    dt = np.maximum(np.diff([t * 1e-9 for t, _ in commands]), TICK_S)  # commands 10 ms apart, or at once
    rate = np.abs(np.diff(qd, axis=0)) / dt[:, None] / RobotLimits().a_max[3:]  # fraction of the bound
    assert len(commands) > 50 and np.abs(qd).max() > 0.05  # the arm is asked to move
    if velocity_state == "commanded":
        assert rate.max() <= 1.05, rate.max()
    else:
        assert rate.max() > 3.0, rate.max()


def test_stale_state_commands_zero_and_reports_degraded(controller: HTMPC) -> None:
    run = make_run(controller)
    logic, config = run.logic, run.logic.config
    run.script.window = task_window(ee_up_tasks(run.script.pose))
    run.for_s(0.5)
    assert any(moving(c) for c in run.since(0)) and not logic.degraded()
    before = run.last_status.fallback_count
    run.script.pause()
    paused_ns = run.clock.wall_ns()
    run.for_s(0.5)
    held = run.last_status
    assert held.fallback_count >= before + 2 and held.window_ids == ()
    assert held.last_fallback is not None and held.last_fallback.startswith(
        "state: no base pose, arm joints, base odometry")
    stale_ns = paused_ns + round((config.state_timeout_s + TICK_S) * 1e9)
    assert run.since(stale_ns) and not any(moving(c) for c in run.since(stale_ns))
    assert logic.degraded()
    run.script.resume()
    resumed_ns = run.clock.wall_ns()
    run.for_s(0.5)
    assert any(moving(c) for c in run.since(resumed_ns))
    logic.degraded()  # the status period that saw the fault
    run.for_s(0.3)
    assert not logic.degraded()  # running again


def test_a_device_fault_of_one_driver_stops_the_whole_robot_and_is_the_fallback_reason(controller: HTMPC) -> None:
    run = make_run(controller)
    logic = run.logic
    run.script.window = task_window(ee_up_tasks(run.script.pose))
    run.for_s(0.5)
    assert any(moving(c) and any(c.twist) for c in run.since(0))  # arm and base both asked to move
    run.script.device_faults = {"ur10": "Protective stop: C153A0; robot state: safety mode PROTECTIVE_STOP"}
    faulted_ns = run.clock.wall_ns()
    run.for_s(0.5)
    assert run.since(faulted_ns) and not any(moving(c) or any(c.twist) for c in run.since(faulted_ns))
    held = run.last_status
    assert held.last_fallback == "device: ur10: Protective stop: C153A0; robot state: safety mode PROTECTIVE_STOP"
    assert logic.degraded()
    run.script.device_faults = {}
    cleared_ns = run.clock.wall_ns()
    run.for_s(0.5)
    assert any(moving(c) for c in run.since(cleared_ns))  # the fault cleared: the controller plans again


def test_a_second_source_on_an_input_holds_the_controller_until_an_operator_resumes(controller: HTMPC) -> None:
    """Issue 21: a forged state/base/pose made the controller drive the real base 0.40 m, a forged window was
    followed. Now the bus layer's evidence of a second source holds the controller: zero, no step, no window."""
    run = make_run(controller)
    logic = run.logic
    run.script.window = task_window(ee_up_tasks(run.script.pose))
    run.for_s(0.5)
    assert any(moving(c) for c in run.since(0))
    # A forged pose 0.4 m off, beside the real one (the bus layer saw two ids on state/base/pose).
    run.script.pose = (0.4, 0.0, 0.0)
    run.script.conflict = f"2 ids publish {Keys('mm1').state_base_pose} at once (mocap-1, intruder-1)"
    forged_ns = run.clock.wall_ns()
    run.for_s(1.0)
    assert run.since(forged_ns) and not any(moving(c) for c in run.since(forged_ns))
    assert logic.degraded() and "second source" in (run.last_status.last_fallback or "")
    assert (logic.hold.detail or "").startswith("holding the robot:")
    run.script.resumes = 1  # refused: the forger still publishes
    run.for_s(0.5)
    assert logic.hold.reason is not None and "refused" in (logic.hold.detail or "")
    run.script.conflict, run.script.pose = None, (0.0, 0.0, 0.0)  # the forger is gone
    quiet_ns = run.clock.wall_ns()
    run.for_s(1.0)
    assert not any(moving(c) for c in run.since(quiet_ns))  # still held: nobody resumed
    run.script.resumes = 2
    resumed_ns = run.clock.wall_ns()
    run.for_s(0.5)
    assert logic.hold.reason is None and any(moving(c) for c in run.since(resumed_ns))


def test_unusable_windows_and_states_are_rejected_and_counted(controller: HTMPC) -> None:
    run = make_run(controller)
    logic = run.logic
    good = task_window(ee_up_tasks(run.script.pose))
    run.script.window = good
    run.for_s(0.3)
    assert any(moving(c) for c in run.since(0))
    # A valid message the controller cannot use: an unreachable task. The previous window is kept.
    far = Task(id="far", kind="base", reference=TaskReference.waypoint((50.0, 0.0)), tolerance_m=0.1, hold_s=0.0)
    run.script.window = task_window((far,), l_o=1)
    run.for_s(0.2)
    assert logic.rejected_inputs == 1
    assert "rejected task window" in (run.last_status.last_fallback or "")
    assert run.last_status.window_ids == ("ee_up", "base_x")
    # A state the controller cannot plan from: a non-finite state never reaches it from a valid message, so
    # the controller is made to refuse it here (an InputError from its step).
    real_step = logic.controller.step

    def refuse(*_args: object, **_kwargs: object) -> object:
        raise InputError("measured state: positions [3] are implausible")

    logic.controller.step = refuse  # type: ignore[method-assign]
    try:
        refused_ns = run.clock.wall_ns()
        run.for_s(0.3)
    finally:
        logic.controller.step = real_step  # type: ignore[method-assign]
    assert logic.rejected_inputs >= 2 and "rejected input" in (run.last_status.last_fallback or "")
    late = refused_ns + round(0.15 * 1e9)  # the plan of the step before expires within a control period
    assert run.since(late) and not any(moving(c) for c in run.since(late))
    back_ns = run.clock.wall_ns()
    run.for_s(0.3)
    assert any(moving(c) for c in run.since(back_ns)) and run.last_status.window_ids == ("ee_up", "base_x")


def test_a_window_stamped_far_from_the_clock_is_not_followed(controller: HTMPC) -> None:
    run = make_run(controller)
    logic = run.logic
    run.script.window = task_window(ee_up_tasks(run.script.pose))
    run.for_s(0.3)
    assert run.last_status.window_ids == ("ee_up", "base_x")
    other = ee_up_tasks(run.script.pose, lift_m=-0.1, base_x_m=-1.0)
    renamed = tuple(Task(id=f"{t.id}_2", kind=t.kind, reference=t.reference, tolerance_m=t.tolerance_m,
                         hold_s=t.hold_s) for t in other)
    for stamp_ns in (1_000_000_000, (2255 - 1970) * 31_557_600 * 10**9, -10**9, 10**9):
        if abs(stamp_ns) == 10**9:  # one second before or after the clock now
            stamp_ns += run.clock.wall_ns()
        run.script.window = task_window(renamed, l_o=1, stamp_ns=stamp_ns)
        run.for_s(0.2)
        assert run.last_status.window_ids == ("ee_up", "base_x")  # the previous window is kept
        assert "stamped" in (run.last_status.last_fallback or "")
    assert logic.rejected_inputs == 4  # each refused message counted once, not at every tick
    run.script.window = task_window(renamed, l_o=1)  # the same content stamped now: followed
    run.for_s(0.2)
    assert run.last_status.window_ids == ("ee_up_2", "base_x_2")


def test_a_joint_past_its_bound_is_planned_back_inside_and_the_node_recovers(controller: HTMPC) -> None:
    """Item 8: the shoulder pan 0.3 rad below its bound (0 rad), as a driver fault could leave it: the node
    does not refuse the state; its commands drive the joint back inside and it is not degraded."""
    run = make_run(controller)
    logic = run.logic
    q = list(ARM_HOME)
    q[0] = -0.3
    run.script.q = tuple(q)
    run.script.window = task_window(ee_up_tasks(run.script.pose))
    run.for_s(0.1)
    for _ in range(80):  # the arm follows its commands (a perfect servo), 0.8 s
        run.for_s(TICK_S)
        qd = run.commands[-1][1].qd
        run.script.q = tuple(qi + TICK_S * vi for qi, vi in zip(run.script.q, qd, strict=True))
    assert run.script.q[0] > 0.0, run.script.q  # back inside within a few control steps
    assert logic.rejected_inputs == 0
    logic.degraded()  # the status period of the excursion (a fallback there would show)
    run.for_s(0.3)
    assert not logic.degraded()


def test_an_empty_window_brakes_and_a_missing_state_waits(controller: HTMPC) -> None:
    run = make_run(controller)
    empty = ControlInputs(Input(), Input(), Input(), None)
    assert run.logic.tick(empty, Now.of(run.clock)) == VelocityCommand.zero()
    status = run.logic.control_step(empty, run.clock.wall_ns()).status
    assert status.fallback_count == 0 and status.window_ids == ()  # waiting for the first state is no failure
    run.script.window = task_window(())
    run.for_s(0.3)
    assert run.last_status.window_ids == () and run.logic.plan is not None  # a stopping plan
    assert not any(moving(c) for c in run.since(0))


# --- the engines ------------------------------------------------------------------------------------
class Recorder:
    def __init__(self) -> None:
        self.commands: list[VelocityCommand] = []
        self.statuses: list[StatusReport] = []
        self.steps: list[int] = []


def test_lockstep_serves_each_instant_once_its_inputs_are_in(controller: HTMPC) -> None:
    """Scripted lockstep inputs: one instant per tick, a solve every 10th, a step request per instant."""
    config = HTMPCNodeConfig(session=peer_config(), lockstep=True, lockstep_wait_s=0.05)
    logic = ControlLogic(controller, config.control_settings(), epoch_ns=0)
    out = Recorder()
    state: dict[str, object] = {"instant": 0, "window": True}

    def messages() -> ControlInputs:
        t = int(state["instant"])  # type: ignore[call-overload]
        window = task_window(ee_up_tasks((0.0, 0.0, 0.0)), stamp_ns=t) if state["window"] else None
        return ControlInputs(
            Input.current(BasePose(stamp_ns=t, transmit_stamp_ns=t, seq=0, x=0.0, y=0.0, yaw=0.0)),
            Input.current(ArmJointState(stamp_ns=t, seq=0, q=ARM_HOME, qd=(0.0,) * 6)),
            Input.current(BaseOdometry(stamp_ns=t, seq=0, vx=0.0, vy=0.0, wz=0.0, x=None, y=None, yaw=None)),
            window)

    engine = LockstepControl(logic, config, gate=InstantGate(lambda: False), messages=messages,
                             publish_command=out.commands.append, publish_status=out.statuses.append,
                             request_step=out.steps.append, stopping=lambda: False, log=logic._log)
    start_ns = 3 * config.instant_ns
    state["instant"] = start_ns
    for k in range(12):
        engine.tick()
        assert engine.now_ns() == start_ns + k * config.instant_ns
        state["instant"] = int(state["instant"]) + config.instant_ns  # type: ignore[call-overload]
    assert out.steps == [start_ns + k * config.instant_ns for k in range(12)]
    assert len(out.statuses) == 2 and all(s.window_ids == ("ee_up", "base_x") for s in out.statuses)
    assert len(out.commands) == 12 + 2 and any(moving(c) for c in out.commands)
    # A missing input: after lockstep_wait_s the instant goes on with the newest inputs (a warning).
    state["window"] = False
    engine.tick()
    assert out.steps[-1] == start_ns + 12 * config.instant_ns
    engine.shutdown()
    assert out.commands[-1] == VelocityCommand.zero()


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")  # the thread's traceback
def test_a_failing_control_thread_stops_the_node_at_zero(controller: HTMPC) -> None:
    """A bug in the control thread must not leave a node that runs on without a controller."""
    clock = FakeClock()
    config = HTMPCNodeConfig(session=peer_config())
    logic = ControlLogic(controller, config.control_settings(), epoch_ns=clock.wall_ns())
    script = Script(clock)
    # The engine runs on the system clock: the window is stamped on it (the state on the fake clock: unchecked).
    script.window = task_window(ee_up_tasks(script.pose), stamp_ns=time.time_ns())
    out = Recorder()
    lock = threading.Lock()

    def publish(command: VelocityCommand) -> None:
        with lock:
            out.commands.append(command)

    def broken(*_args: object) -> None:
        raise ValueError("a bug in the controller")

    logic.solve = broken  # type: ignore[method-assign,assignment]
    engine = RealTimeControl(logic, config, inputs=script.inputs, publish_command=publish,
                             publish_status=out.statuses.append, log=logic._log)
    deadline = time.monotonic() + 10.0
    with pytest.raises(RuntimeError, match="control thread failed") as failure:
        while time.monotonic() < deadline:
            engine.tick()
            time.sleep(TICK_S)
    assert isinstance(failure.value.__cause__, ValueError)
    engine.shutdown()
    assert out.commands[-1] == VelocityCommand.zero()


# --- the process over Zenoh: real time --------------------------------------------------------------
@pytest.mark.realtime
def test_the_node_on_the_bus_keeps_its_rates_drops_bad_payloads_and_stops_at_zero(
        router: str, observer: zenoh.Session, controller: HTMPC) -> None:
    """Over >= 2 s of wall time: commands at >= 60 % of 100 Hz and statuses at >= 60 % of 10 Hz (never more
    than nominal plus each plan's first command); malformed payloads are dropped and counted."""
    arms = Inbox(observer, KEYS.cmd_arm_joint_velocity, ArmJointVelocityCommand)
    twists = Inbox(observer, KEYS.cmd_base_twist, BaseTwistCommand)
    statuses = Inbox(observer, KEYS.ctrl_status, ControllerStatus)
    reports = Inbox(observer, KEYS.status("htmpc"), NodeStatus)
    good = json.loads(task_window(ee_up_tasks((0.0, 0.0, 0.0))).encode())
    malformed = [
        (KEYS.state_arm_joints, b"\x00\xff garbage"),
        (KEYS.state_base_pose, json.dumps({"type": "BasePose", "stamp_ns": 1, "seq": 1, "x": math.nan, "y": 0,
                                           "yaw": 0}).encode()),
        (KEYS.plan_tasks, json.dumps({**good, "tasks": [{**good["tasks"][0], "kind": "arm"}]}).encode()),
    ]
    node = HTMPCNode(HTMPCNodeConfig(session=fast_peer(router), status_period_s=0.2), controller)
    with ScriptedState(observer) as state, running(node):
        state.window = task_window(ee_up_tasks(state.pose))
        wait_until(lambda: any(s.window_ids for s in statuses.messages()), "a solved step", timeout_s=20.0)
        start = time.monotonic()
        time.sleep(2.5)
        end = time.monotonic()
        for key, payload in malformed:
            observer.put(key, payload)
        wait_until(lambda: node.dropped_messages == len(malformed), "the malformed payloads to be dropped")
        wait_until(lambda: reports.messages(), "a NodeStatus")
    span = end - start
    arm_count = len([t for t, _ in arms.items if start <= t < end])
    status_count = len([t for t, _ in statuses.items if start <= t < end])
    assert 0.6 * 100 * span <= arm_count <= (100 + 10) * span + 5, arm_count
    assert 0.6 * 10 * span <= status_count <= 10 * span + 2, status_count
    solved = [s for t, s in statuses.items if start <= t < end and s.window_ids == ("ee_up", "base_x")]
    assert len(solved) >= 0.6 * status_count
    assert any(not is_zero(tw) for tw in twists.messages(start))
    wait_until(lambda: stopped_last(arms, twists), "zero commands on shutdown")
    for inbox in (arms, twists, statuses, reports):
        inbox.close()


@pytest.mark.realtime
def test_the_entry_point_runs_with_empty_settings_and_stops_at_zero(
    router: str, observer: zenoh.Session, tmp_path: Path
) -> None:
    profile = tmp_path / "profile.yaml"
    profile.write_text(f"robot: mm1\nrouter: {router}\nlease_ms: {LEASE_MS}\ngroups: [[htmpc]]\n"
                       "processes: {htmpc: {module: htmpc.node, settings: {}}}\n")
    twists = Inbox(observer, KEYS.cmd_base_twist, BaseTwistCommand)
    arms = Inbox(observer, KEYS.cmd_arm_joint_velocity, ArmJointVelocityCommand)
    with ScriptedState(observer) as state:
        process = subprocess.Popen([sys.executable, "-m", "htmpc.node", "--profile", str(profile)], cwd=REPO)
        try:
            wait_until(lambda: twists.messages(), "commands from the process", timeout_s=60.0)
            state.window = task_window(ee_up_tasks(state.pose))
            wait_until(lambda: any(not is_zero(tw) for tw in twists.messages()), "a motion command")
            process.send_signal(signal.SIGTERM)
            assert process.wait(timeout=10.0) == 0
        finally:
            process.kill()
            process.wait()
    wait_until(lambda: stopped_last(arms, twists), "zero commands last")
    for inbox in (twists, arms):
        inbox.close()
