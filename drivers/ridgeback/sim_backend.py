"""Ridgeback backend ``sim``: the simulated base of simplant, over the plant keys."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from drivers.ridgeback.backend import BaseBackend, BaseReading
from drivers.ridgeback.config import RidgebackConfig
from htmpc_stack.messages import BaseTwistCommand, PlantBaseState
from htmpc_stack.node import Node


class SimBaseBackend(BaseBackend):
    """Sends the base-frame twist on ``plant/cmd/base``; odometry is the true twist from ``plant/state/base``."""

    def __init__(self, node: Node, config: RidgebackConfig) -> None:
        del config  # the simulated base needs no connection settings
        self._command = node.publisher(node.keys.plant_cmd_base, BaseTwistCommand, express=True)
        self._state = node.subscribe(node.keys.plant_state_base, PlantBaseState)
        self._last: PlantBaseState | None = None

    def send(self, velocity: NDArray[np.float64]) -> None:
        vx, vy, wz = (float(v) for v in velocity)
        self._command.publish(vx=vx, vy=vy, wz=wz)

    def read(self) -> BaseReading | None:
        state = self._state.get()
        if state is None or state is self._last:
            return None
        self._last = state
        return BaseReading(stamp_ns=state.stamp_ns, vx=state.vx, vy=state.vy, wz=state.wz)
