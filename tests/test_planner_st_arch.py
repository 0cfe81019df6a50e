"""The single-task architecture through the planner's logic and the controller's conversions (issue 22).

ST-Arch completes a base pose only at its heading (``yaw_tolerance``) and stopped (``stop_speed``): the
controller must be told the heading, the EE task that follows must hold the base where it stopped, and the
progress must say which check keeps a task from completing. Logic on a fake clock; no bus.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import ARM_HOME

from htmpc.model import RobotModel
from htmpc.node.convert import tasks_from_window, yaw_near_reference
from htmpc.params import RobotLimits
from htmpc.tasks import BasePoseTask, EEPositionTask
from htmpc_stack.messages import ArmJointState, BaseOdometry, BasePose, TaskWindow
from htmpc_stack.runtime import FakeClock, Input, Now
from planner.architectures import EEWaypoint, SingleTaskArchitecture
from planner.logic import PlannerInputs, PlannerLogic, PlannerOutput
from planner.mission import Completion, Measurement
from planner.scenarios import DELIVERY_EE_TARGETS

ROBOT = RobotModel()
TICK_S = 0.05
ST = SingleTaskArchitecture()


class Planner:
    """The planner's logic on a fake clock, fed the base pose and twist the test sets."""

    def __init__(self, headings: tuple[float, ...] = (-1.57,)) -> None:
        waypoints = [EEWaypoint(DELIVERY_EE_TARGETS[1], name="blue")][: len(headings)]
        self.mission = ST.mission(waypoints, headings)
        self.clock = FakeClock()
        self.logic = PlannerLogic(self.mission, ROBOT, epoch_ns=self.clock.wall_ns(), state_timeout_s=0.5)
        self.pose = (0.0, 0.0, 0.0)
        self.twist = (0.0, 0.0, 0.0)

    def inputs(self) -> PlannerInputs:
        stamp = self.clock.wall_ns()
        x, y, yaw = self.pose
        vx, vy, wz = self.twist
        return PlannerInputs(
            Input(BasePose(stamp_ns=stamp, seq=0, x=x, y=y, yaw=yaw), 0.0, 1),
            Input(ArmJointState(stamp_ns=stamp, seq=0, q=ARM_HOME, qd=(0.0,) * 6), 0.0, 1),
            Input(BaseOdometry(stamp_ns=stamp, seq=0, vx=vx, vy=vy, wz=wz, x=None, y=None, yaw=None), 0.0, 1))

    def run(self, seconds: float) -> PlannerOutput:
        out = None
        for _ in range(max(1, round(seconds / TICK_S))):
            out = self.logic.tick(self.inputs(), Now.of(self.clock))
            self.clock.advance(TICK_S)
        assert out is not None
        return out


def goal_pose() -> tuple[float, float, float]:
    return tuple(ST.base_pose(DELIVERY_EE_TARGETS[1], -1.57).tolist())  # type: ignore[return-value]


def test_an_st_base_pose_reaches_the_controller_with_its_heading() -> None:
    """The defect of issue 22: the base pose went out as a 'base' (x, y) task, so the controller never turned
    the base and the pose never completed (0.0 mm position error, the heading 1.57 rad off)."""
    planner = Planner()
    out = planner.run(TICK_S)
    assert out.window is not None
    (task,) = out.window.tasks
    assert task.kind == "base_pose" and task.id == "base_to_blue"
    gx, gy, gyaw = goal_pose()
    assert task.reference.points[-1] == pytest.approx((gx, gy, gyaw))
    assert task.reference.points[0] == pytest.approx((0.0, 0.0, 0.0))
    (converted,) = tasks_from_window(TaskWindow(stamp_ns=0, seq=0, l_o=0, tasks=out.window.tasks),
                                     planner.logic.epoch_ns, RobotLimits())
    assert isinstance(converted, BasePoseTask)
    # The line (3.7 s at 0.5 m/s) and the turn (3.1 s at 0.5 rad/s) run side by side from the anchor.
    line_s, turn_s = math.hypot(gx, gy) / ST.cruise_speed, 1.57 / ST.yaw_rate
    mid = converted.reference.at(turn_s)
    assert mid[2] == pytest.approx(-1.57) and mid[0] == pytest.approx(gx * turn_s / line_s)
    assert converted.reference.at(line_s + 1.0) == pytest.approx((gx, gy, gyaw))


def test_the_progress_says_which_check_keeps_a_task_from_completing() -> None:
    planner = Planner()
    gx, gy, gyaw = goal_pose()
    planner.pose = (gx, gy, 0.0)  # at the position, not at the heading: what the stack showed
    progress = planner.run(0.2).progress
    assert progress.task_id == "base_to_blue"
    assert progress.error_m == pytest.approx(0.0, abs=1e-9)
    assert progress.blocked_by is not None and "heading" in progress.blocked_by and "1.570" in progress.blocked_by
    planner.pose, planner.twist = (gx, gy, gyaw), (0.02, 0.0, 0.0)
    progress = planner.run(0.2).progress
    assert progress.blocked_by is not None and "speed 0.020" in progress.blocked_by
    planner.pose, planner.twist = (gx + 0.3, gy, gyaw), (0.0, 0.0, 0.0)
    progress = planner.run(0.2).progress
    assert progress.blocked_by is not None and "position error 0.300 m" in progress.blocked_by
    assert progress.error_m == pytest.approx(0.3)
    planner.pose = (gx, gy, gyaw)
    progress = planner.run(TICK_S).progress
    assert progress.task_id == "blue" and progress.blocked_by is not None  # the EE is far from its target


def test_the_st_ee_task_holds_the_base_where_it_stopped() -> None:
    """ST-Arch moves the arm alone: its EE task goes out below a task that holds the base pose measured when
    the EE task started (as in process, experiments/mission_run.py)."""
    planner = Planner()
    gx, gy, gyaw = goal_pose()
    stopped = (gx + 0.01, gy - 0.01, gyaw + 0.01)
    planner.pose = stopped
    out = planner.run(0.1)
    assert out.progress.task_id == "blue" and out.window is not None and out.window.l_o == 1
    hold, ee = out.window.tasks
    assert (hold.kind, ee.kind, ee.id) == ("base_pose", "ee", "blue")
    assert hold.id != ee.id and hold.reference.points == (pytest.approx(stopped),)
    converted = tasks_from_window(TaskWindow(stamp_ns=0, seq=0, l_o=1, tasks=out.window.tasks), 0, RobotLimits())
    assert [type(t) for t in converted] == [BasePoseTask, EEPositionTask]


def test_the_ht_arch_window_is_unchanged_by_the_st_mapping() -> None:
    from planner.architectures import HierarchicalTaskArchitecture  # noqa: PLC0415

    mission = HierarchicalTaskArchitecture().mission([EEWaypoint(DELIVERY_EE_TARGETS[1], name="blue")])
    logic = PlannerLogic(mission, ROBOT, epoch_ns=0, state_timeout_s=0.5)
    planner = Planner()
    out = logic.tick(planner.inputs(), Now.of(FakeClock()))
    assert out.window is not None and [(t.id, t.kind) for t in out.window.tasks] == [("base_to_blue", "base"),
                                                                                      ("blue", "ee")]


@pytest.mark.parametrize(("measured", "reference", "expected"), [
    (3.1, -3.2, 3.1 - 2 * math.pi),  # the heading turns past -π; the state's yaw is wrapped to [-π, π)
    (-3.1, 3.2, -3.1 + 2 * math.pi),
    (1.0, 1.2, 1.0),
    (-3.0, -4.5, -3.0),  # within π of the reference already
])
def test_the_controller_takes_the_measured_yaw_on_the_branch_of_the_heading_reference(
        measured: float, reference: float, expected: float) -> None:
    pose_task = BasePoseTask(_constant((0.0, 0.0, reference)), name="p")
    assert yaw_near_reference(measured, (pose_task,), 0.0) == pytest.approx(expected)
    ee_only = EEPositionTask(_constant((1.0, 0.0, 0.8)), name="e")
    assert yaw_near_reference(measured, (ee_only,), 0.0) == measured  # no heading task: the yaw is free


def _constant(point: tuple[float, float, float]):  # type: ignore[no-untyped-def]
    from htmpc.references import ConstantReference  # noqa: PLC0415

    return ConstantReference(np.array(point))


def test_the_completion_reports_the_first_unmet_check_in_words() -> None:
    mission = ST.mission([EEWaypoint(DELIVERY_EE_TARGETS[1], name="blue")], [-1.57])
    base = mission.tasks[0]
    gx, gy, gyaw = goal_pose()
    active = base.activate(0, Measurement(0.0, np.zeros(3), np.zeros(3)))
    at_goal = Measurement(1.0, np.zeros(3), np.array([gx, gy, gyaw]))
    assert active.unmet(at_goal) is None and active.satisfied(at_goal)
    turned = Measurement(1.0, np.zeros(3), np.array([gx, gy, gyaw + 2 * math.pi + 0.01]))
    assert active.unmet(turned) is None  # the heading is compared wrapped
    moving = Measurement(1.0, np.zeros(3), np.array([gx, gy, gyaw]), np.array([0.0, 0.0, 0.05]))
    assert "speed 0.050" in (active.unmet(moving) or "") and not active.satisfied(moving)
    assert Completion(0.05, stop_speed=0.01).stop_speed == 0.01
