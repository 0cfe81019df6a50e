"""Ridgeback backend ``sim``: the simulated base of simplant, over the plant keys."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from drivers.ridgeback.backend import BaseBackend, BaseReading
from drivers.ridgeback.config import RidgebackConfig
from htmpc_stack.messages import BaseTwistCommand, PlantBaseState
from htmpc_stack.node import Node


class SimBaseBackend(BaseBackend):
    """Sends the base-frame twist on ``plant/cmd/base``; odometry is the true twist from ``plant/state/base``.

    Each plant state is announced as it arrives (on Zenoh's thread), repeats of a stamp included.
    """

    device = "the simulated base"
    supports_lockstep = True
    announces_readings = True

    def __init__(self, node: Node, config: RidgebackConfig) -> None:
        del config  # the simulated base needs no connection settings
        self._command = node.publisher(node.keys.plant_cmd_base, BaseTwistCommand, express=True)
        self._state = node.subscribe(node.keys.plant_state_base, PlantBaseState, on_message=self._on_state)
        self._last: PlantBaseState | None = None

    def send(self, velocity: NDArray[np.float64], *, stamp_ns: int | None = None, source_stamp_ns: int = 0) -> None:
        vx, vy, wz = (float(v) for v in velocity)
        self._command.publish(stamp_ns=stamp_ns, vx=vx, vy=vy, wz=wz, source_stamp_ns=source_stamp_ns)

    def read(self) -> BaseReading | None:
        state = self._state.get()
        if state is None or state is self._last:
            return None
        self._last = state
        return _reading(state)

    def _on_state(self, state: PlantBaseState) -> None:
        self.announce(_reading(state))


def _reading(state: PlantBaseState) -> BaseReading:
    return BaseReading(stamp_ns=state.stamp_ns, vx=state.vx, vy=state.vy, wz=state.wz)
