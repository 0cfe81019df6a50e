"""The UR10 driver process: :class:`drivers.velocity_driver.VelocityDriver` for the arm."""

from __future__ import annotations

import sys

import numpy as np
from numpy.typing import NDArray

from drivers.ur10.backend import ARM_BACKENDS, ArmReading
from drivers.ur10.config import UR10Config
from drivers.ur10.limits import UR10_LIMITS, UR10_POSITION_BOUNDS
from drivers.velocity_driver import VelocityDriver
from htmpc_stack.keys import Keys
from htmpc_stack.launch import node_main
from htmpc_stack.messages import ArmJointState, ArmJointVelocityCommand


class UR10Driver(VelocityDriver[ArmJointVelocityCommand, ArmReading]):
    """Executes ``cmd/arm/joint_velocity`` within the UR10 limits (velocity, acceleration, and the joint position
    bounds, with the measured positions); publishes ``state/arm/joints``."""

    def __init__(self, config: UR10Config) -> None:
        backend_cls = ARM_BACKENDS.load(config.backend)
        super().__init__(
            config,
            limits=UR10_LIMITS,
            position_bounds=UR10_POSITION_BOUNDS,
            command_key=Keys(config.robot).cmd_arm_joint_velocity,
            command_type=ArmJointVelocityCommand,
            make_backend=lambda node: backend_cls(node, config),
        )
        self._state = self.publisher(self.keys.state_arm_joints, ArmJointState)

    def command_velocity(self, command: ArmJointVelocityCommand) -> NDArray[np.float64]:
        return np.asarray(command.qd)

    def reading_positions(self, reading: ArmReading) -> tuple[float, ...]:
        return reading.q

    def publish_reading(self, reading: ArmReading) -> None:
        self._state.publish(stamp_ns=reading.stamp_ns, q=reading.q, qd=reading.qd)


def main(argv: list[str] | None = None) -> int:
    return node_main("UR10 arm driver", "ur10", UR10Config, UR10Driver, argv, probe=probe)


def probe(config: UR10Config) -> list[str]:
    """``--probe``: the backend's own probe (the ``rtde`` backend asks the controller what it is; the ``sim``
    backend has no device)."""
    return ARM_BACKENDS.probe(config)


if __name__ == "__main__":
    sys.exit(main())
