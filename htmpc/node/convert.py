"""Pure conversions between the bus messages and the controller's types (used by :mod:`htmpc.node` only).

Frames: the controller's model uses world-frame base rates (x', y', yaw'); the odometry measures and
the base driver takes a body-frame twist (v_x forward, v_y left, w_z). With R(yaw) the planar rotation,
[x', y'] = R(yaw) [v_x, v_y] and w_z = yaw' (the G(q) mapping). The state, from the messages, is
:func:`htmpc_stack.state_estimate.state_vector` (shared with the planner). Times: the controller runs on
seconds since an epoch on the stack clock, ``t = (stamp_ns - epoch_ns) * 1e-9``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from htmpc.errors import InputError
from htmpc.params import ARM, RobotLimits
from htmpc.references import ConstantReference, PiecewiseLinearReference, Reference
from htmpc.tasks import BasePoseTask, TrackingTask, task_type
from htmpc_stack import messages as bus
from htmpc_stack.state_estimate import state_vector
from mm_description.frames import world_rates_to_body_twist, wrap_angle
from mm_description.geometry import EE_REACH_M
from stackbase.units import NS_PER_S

__all__ = ["command_fields", "reference_from_message", "state_vector", "tasks_from_window", "yaw_near_reference"]



def command_fields(v: np.ndarray, yaw: float) -> tuple[tuple[float, ...], tuple[float, float, float]]:
    """Split a generalised velocity command (9) [m/s | rad/s] into the arm joint velocities (6) and the
    body-frame base twist (v_x, v_y, w_z) of a base at ``yaw`` [rad]."""
    vx, vy, wz = world_rates_to_body_twist(v[0:3], yaw)
    return tuple(float(qd) for qd in v[ARM]), (float(vx), float(vy), float(wz))


def reference_from_message(ref: bus.TaskReference, epoch_ns: int) -> Reference:
    """The controller's reference for a message reference, on seconds since ``epoch_ns`` [ns]."""
    points = np.array(ref.points, dtype=float)
    if len(ref.t_s) == 1:
        return ConstantReference(points[0])
    times = (ref.start_ns - epoch_ns) / NS_PER_S + np.array(ref.t_s)
    if np.any(np.diff(times) <= 0):
        raise InputError(f"reference sample times {ref.t_s[:3]}... collapse on the controller clock")
    return PiecewiseLinearReference(times, points)


def yaw_near_reference(yaw: float, tasks: Sequence[TrackingTask], t: float) -> float:
    """The measured ``yaw`` [rad] shifted by a whole number of turns to within π of the heading reference at
    ``t`` [s] of the first base pose task in ``tasks``; ``yaw`` itself if none tracks a heading.

    The state's yaw is wrapped to [-π, π) (:func:`state_vector`) while a heading reference turns the short way
    from where the base was, so it may run past ±π: compared unshifted, the base would turn a full circle back.
    """
    for task in tasks:
        if isinstance(task, BasePoseTask):
            reference = float(task.reference.at(t)[2])
            return reference + wrap_angle(yaw - reference)
    return yaw


def _check_workspace(task: bus.Task, limits: RobotLimits) -> None:
    """Reject reference points the robot cannot reach: the base must stay in its position bounds, the EE
    within reach of them."""
    margin = EE_REACH_M if task_type(task.kind).coordinates is None else 0.0  # a point by kinematics: the EE
    lower, upper = limits.q_lower[0:2] - margin, limits.q_upper[0:2] + margin
    xy = np.array(task.reference.points)[:, 0:2]
    outside = np.flatnonzero(np.any((xy < lower) | (xy > upper), axis=1))
    if outside.size:
        i = int(outside[0])
        raise InputError(f"task {task.id!r}: reference point {i} {task.reference.points[i]} is outside the "
                         f"reachable box x, y in [{lower.tolist()}, {upper.tolist()}] m")


def tasks_from_window(window: bus.TaskWindow, epoch_ns: int, limits: RobotLimits) -> list[TrackingTask]:
    """The controller's task window (highest priority first) for a TaskWindow message.

    Each task tracks its reference with the authors' weights, named by its id. Raises InputError for a
    reference outside the robot's reachable box or one whose times collapse on the controller clock.
    """
    tasks: list[TrackingTask] = []
    for task in window.tasks:
        _check_workspace(task, limits)
        reference = reference_from_message(task.reference, epoch_ns)
        tasks.append(task_type(task.kind)(reference, name=task.id, lex_scale=task.lex_scale))
    return tasks
