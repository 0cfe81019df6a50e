"""Task kinds and task classes: one registry from wire name to class to message, points and Jacobians."""

from __future__ import annotations

from typing import get_args

import casadi as ca
import numpy as np
import pytest

from htmpc.controller import HTMPC
from htmpc.errors import ConfigError
from htmpc.htidkc import HTIDKC, HTIDKCConfig
from htmpc.model import Kinematics
from htmpc.node.convert import tasks_from_window
from htmpc.params import NQ, Q_HOME, RobotLimits
from htmpc.references import ConstantReference
from htmpc.tasks import TASK_TYPES, BasePoseTask, BasePositionTask, EEPositionTask, FrameTask, task_type
from htmpc_stack import messages as bus
from mm_description.task_kinds import TASK_KINDS, TASK_POINT_DIM, TaskKind, task_kind

FD_STEP = 1e-6


def test_every_kind_has_one_task_class_declaring_it():
    assert set(TASK_TYPES) == set(TASK_KINDS)
    for name, spec in TASK_KINDS.items():
        cls = task_type(name)
        assert cls.spec is spec and cls.kind == name and cls.dim == spec.dim
        assert cls(ConstantReference(np.zeros(spec.dim))).kind == name
    assert [EEPositionTask.kind, BasePositionTask.kind, BasePoseTask.kind] == ["ee", "base", "base_pose"]


@pytest.mark.parametrize("name", sorted(k for k, spec in TASK_KINDS.items() if spec.on_bus))
def test_a_bus_kind_round_trips_wire_name_class_message(name):
    cls = task_type(name)
    assert TASK_POINT_DIM[name] == cls.dim
    point = tuple(0.1 * (i + 1) for i in range(cls.dim))
    message = bus.TaskWindow(stamp_ns=0, seq=0, l_o=0, tasks=(
        bus.Task(id="t", kind=name, reference=bus.TaskReference.waypoint(point), tolerance_m=0.1, hold_s=0.0),))
    decoded = bus.decode(message.encode(), bus.TaskWindow)
    (task,) = tasks_from_window(decoded, 0, RobotLimits())
    assert type(task) is cls and task.kind == name and task.name == "t"
    np.testing.assert_array_equal(task.reference.at(0.0), point)
    other = next(k for k in TASK_POINT_DIM.values() if k != cls.dim)
    with pytest.raises(bus.MessageError, match=f"needs {cls.dim}-D points, got {other}-D"):
        bus.Task(id="t", kind=name, reference=bus.TaskReference.waypoint((0.0,) * other), tolerance_m=0.1, hold_s=0.0)


def test_the_bus_literal_matches_the_table():
    assert set(get_args(TaskKind)) == {name for name, spec in TASK_KINDS.items() if spec.on_bus} == set(TASK_POINT_DIM)


def test_unknown_kinds_are_config_errors_listing_the_known_ones():
    with pytest.raises(ConfigError, match=r"'arm' unknown; known kinds: \['base', 'base_pose', 'ee'\]"):
        task_type("arm")
    with pytest.raises(ConfigError, match="known kinds"):
        task_kind("arm")
    with pytest.raises(ConfigError, match="known kinds"):
        HTIDKCConfig().gain("base_pose")


def test_controllers_know_their_kinds():
    assert HTMPC.KINDS == TASK_TYPES
    assert dict(HTIDKC.KINDS) == {"ee": EEPositionTask, "base": BasePositionTask}


@pytest.mark.parametrize("cls", list(TASK_TYPES.values()), ids=list(TASK_TYPES))
def test_points_and_jacobians_match_the_robot_and_finite_differences(cls, robot, rng):
    kin = Kinematics(robot)
    point = ca.Function("point", [kin.q], [cls.point(kin)])
    jacobian = ca.Function("jacobian", [kin.q], [cls.jacobian(kin)])
    q = Q_HOME + rng.normal(0.0, 0.3, NQ)
    np.testing.assert_allclose(np.ravel(point(q)), cls.measured_point(robot, q), atol=1e-12)
    fd = np.stack([(np.ravel(point(q + dq)) - np.ravel(point(q - dq))) / (2 * FD_STEP)
                   for dq in FD_STEP * np.eye(NQ)], axis=1)
    np.testing.assert_allclose(np.array(jacobian(q)), fd, atol=1e-7)
    task = cls(ConstantReference(np.zeros(cls.dim)))
    assert task.error(robot, q, 0.0) == pytest.approx(float(np.linalg.norm(cls.measured_point(robot, q))))


def test_a_task_class_without_a_kind_cannot_be_instantiated():
    with pytest.raises(ConfigError, match="declares no task kind"):
        FrameTask(ConstantReference(np.zeros(3)))
