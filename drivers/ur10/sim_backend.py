"""UR10 backend ``sim``: the simulated arm of simplant, over the plant keys."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from drivers.ur10.backend import ArmBackend, ArmReading
from drivers.ur10.config import UR10Config
from htmpc_stack.messages import ArmJointState, ArmJointVelocityCommand
from htmpc_stack.node import Node


class SimArmBackend(ArmBackend):
    """Sends joint velocities on ``plant/cmd/arm`` and reads the true joint state from ``plant/state/arm``.

    Each plant state is announced as it arrives (on Zenoh's thread), repeats of a stamp included.
    """

    announces_readings = True
    supports_lockstep = True
    device = "the simulated arm"

    def __init__(self, node: Node, config: UR10Config) -> None:
        del config  # the simulated arm needs no connection settings
        self._command = node.publisher(node.keys.plant_cmd_arm, ArmJointVelocityCommand, express=True)
        self._state = node.subscribe(node.keys.plant_state_arm, ArmJointState, on_message=self._on_state)
        self._last: ArmJointState | None = None

    def send(self, velocity: NDArray[np.float64], *, stamp_ns: int | None = None, source_stamp_ns: int = 0) -> None:
        self._command.publish(stamp_ns=stamp_ns, qd=velocity, source_stamp_ns=source_stamp_ns)

    def read(self) -> ArmReading | None:
        state = self._state.get()
        if state is None or state is self._last:
            return None
        self._last = state
        return _reading(state)

    def _on_state(self, state: ArmJointState) -> None:
        self.announce(_reading(state))


def _reading(state: ArmJointState) -> ArmReading:
    return ArmReading(stamp_ns=state.stamp_ns, q=state.q, qd=state.qd)
