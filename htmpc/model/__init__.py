"""Robot model: Pinocchio description of the 9-DoF mobile manipulator and its CasADi kinematics."""

from htmpc.model.collision import CollisionModel, Sphere
from htmpc.model.kinematics import Kinematics
from htmpc.model.robot import RobotModel, ur10_urdf_path

__all__ = ["CollisionModel", "Kinematics", "RobotModel", "Sphere", "ur10_urdf_path"]
