"""CasADi kinematics against Pinocchio, and the robot model against the authors' numbers."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from htmpc.errors import ModelError
from htmpc.model import CollisionModel, Kinematics
from htmpc.params import Q_HOME


def random_configurations(robot, rng, count=20):
    lo, hi = robot.limits.q_lower.copy(), robot.limits.q_upper.copy()
    lo[:2], hi[:2] = -3.0, 3.0
    return [rng.uniform(lo, hi) for _ in range(count)]


def test_ee_home_matches_authors_robot(robot):
    # REFERENCE.md: about (1.48985, 0.17431, 0.7079) m with calibrated joints; nominal UR10 within 3 mm.
    np.testing.assert_allclose(robot.ee_position(Q_HOME), [1.48985, 0.17431, 0.7079], atol=3e-3)


@pytest.mark.parametrize("frame", ["ee", "tool0", "wrist_1_link", "forearm_link", "upper_arm_link", "mobile_base"])
def test_casadi_fk_and_jacobian_match_pinocchio(robot, rng, frame):
    kin = Kinematics(robot)
    expr = kin.position(frame)
    fk = kin.function("fk", expr)
    jac = kin.function("fk_jacobian", ca.jacobian(expr, kin.q))
    for q in random_configurations(robot, rng):
        np.testing.assert_allclose(np.array(fk(q)).ravel(), robot.frame_position(q, frame), atol=1e-9)
        np.testing.assert_allclose(np.array(jac(q)), robot.frame_jacobian(q, frame), atol=1e-9)


def test_collision_centres_and_distances_match_pinocchio(robot, rng):
    kin = Kinematics(robot)
    col = CollisionModel()
    dist = kin.function("sd", col.distances(kin))
    dist_jac = kin.function("sdj", ca.jacobian(col.distances(kin), kin.q))
    for q in random_configurations(robot, rng, 5):
        centres = {}
        for s in col.spheres:
            placement = robot.model.frames[robot.frame_id(s.frame)]
            import pinocchio as pin  # noqa: PLC0415

            pin.forwardKinematics(robot.model, robot.data, q)
            oMf = pin.updateFramePlacement(robot.model, robot.data, robot.frame_id(s.frame))
            centres[s.name] = oMf.act(np.array(s.offset))
            assert placement.name == s.frame
        expected = []
        for a, b in col.pairs:
            d = centres[a.name] - centres[b.name]
            if a.vertical_cylinder or b.vertical_cylinder:
                d = d[:2]
            expected.append(np.linalg.norm(d) - a.radius - b.radius)
        np.testing.assert_allclose(np.array(dist(q)).ravel(), expected, atol=1e-9)
        # Jacobian against central finite differences.
        eps = 1e-6
        fd = np.column_stack([
            (np.array(dist(q + eps * e)).ravel() - np.array(dist(q - eps * e)).ravel()) / (2 * eps)
            for e in np.eye(9)
        ])
        np.testing.assert_allclose(np.array(dist_jac(q)), fd, atol=1e-6)


def test_home_configuration_is_collision_free(robot):
    kin = Kinematics(robot)
    col = CollisionModel()
    d = np.array(kin.function("sd", col.distances(kin))(Q_HOME)).ravel()
    assert len(d) == 24
    assert d.min() > 0.05


def test_unknown_frame_lists_known_frames(robot):
    with pytest.raises(ModelError, match="known frames: .*tool0"):
        robot.frame_id("gripper")
