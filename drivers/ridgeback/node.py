"""The Ridgeback driver process: :class:`drivers.velocity_driver.VelocityDriver` for the base."""

from __future__ import annotations

import sys

import numpy as np
from numpy.typing import NDArray

from drivers.ridgeback.backend import BASE_BACKENDS, BaseReading
from drivers.ridgeback.config import RidgebackConfig
from drivers.ridgeback.limits import RIDGEBACK_LIMITS
from drivers.velocity_driver import VelocityDriver
from htmpc_stack.keys import Keys
from htmpc_stack.launch import node_main
from htmpc_stack.messages import BaseOdometry, BaseTwistCommand


class RidgebackDriver(VelocityDriver[BaseTwistCommand, BaseReading]):
    """Executes ``cmd/base/twist`` (base frame) within the Ridgeback limits; publishes ``state/base/odom``.

    The odometry carries the twist only (its pose fields are null): the base pose comes from motion capture.
    No position limits here: the base's bounds (x, y, yaw) are the controller's world-frame workspace, and the
    driver knows neither the pose nor the world frame (mocap does), only the body-frame twist.
    """

    def __init__(self, config: RidgebackConfig) -> None:
        backend_cls = BASE_BACKENDS.load(config.backend)
        super().__init__(
            config,
            limits=RIDGEBACK_LIMITS,
            command_key=Keys(config.robot).cmd_base_twist,
            command_type=BaseTwistCommand,
            make_backend=lambda node: backend_cls(node, config),
        )
        self._odometry = self.publisher(self.keys.state_base_odom, BaseOdometry)

    def command_velocity(self, command: BaseTwistCommand) -> NDArray[np.float64]:
        return np.array([command.vx, command.vy, command.wz])

    def publish_reading(self, reading: BaseReading) -> None:
        self._odometry.publish(
            stamp_ns=reading.stamp_ns, vx=reading.vx, vy=reading.vy, wz=reading.wz, x=None, y=None, yaw=None
        )


def main(argv: list[str] | None = None) -> int:
    return node_main("Ridgeback base driver", "ridgeback", RidgebackConfig, RidgebackDriver, argv,
                     probe=BASE_BACKENDS.probe)


if __name__ == "__main__":
    sys.exit(main())
