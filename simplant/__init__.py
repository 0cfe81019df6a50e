"""simplant: the MuJoCo physics stand-in for the mobile manipulator hardware (library, no I/O).

A holonomic Ridgeback base (x, y, yaw) carrying a UR10, velocity-servoed on all 9 DoF at 500 Hz, in the
delivery scene (chairs, people as movable mocap bodies). Run it in lockstep (call ``Plant.step``
directly) or in real time (pace the same loop with ``RealTimePacer``); see ``simplant.plant``.
"""

from simplant.config import MeasurementNoise, PlantConfig
from simplant.errors import PlantError
from simplant.pacer import RealTimePacer
from simplant.plant import Plant
from simplant.robot import ARM_JOINT_NAMES, BASE_JOINT_NAMES, JOINT_NAMES, Q_HOME, VELOCITY_BOUNDS
from simplant.robot_model import BASE_BODY
from simplant.scene import CHAIR_NAMES, DELIVERY_EE_TARGETS_M, PERSON_NAMES
from simplant.state import PlantArmState, PlantState
from simplant.viewer import launch_viewer

__all__ = [
    "ARM_JOINT_NAMES",
    "BASE_BODY",
    "BASE_JOINT_NAMES",
    "CHAIR_NAMES",
    "DELIVERY_EE_TARGETS_M",
    "JOINT_NAMES",
    "PERSON_NAMES",
    "Q_HOME",
    "VELOCITY_BOUNDS",
    "PlantArmState",
    "MeasurementNoise",
    "Plant",
    "PlantConfig",
    "PlantError",
    "PlantState",
    "RealTimePacer",
    "launch_viewer",
]
