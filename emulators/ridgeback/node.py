"""The Ridgeback emulator as a stack process on simplant's base: ``python -m emulators.ridgeback.node --profile FILE``.

A :class:`~htmpc_stack.node.Node` whose tick is the emulator's control tick (``start(clock=False)`` and one
:meth:`RidgebackEmulator.step` per tick at ``rate_hz``), with the wheels of simplant's base
(:class:`PlantWheelSource`: the drivers' commanded wheel speeds go out as a twist on ``plant/cmd/base``,
``plant/state/base`` comes back as wheel speeds). The Ridgeback driver (``backend: can``) talks CAN to it
over the SLCAN (and/or socketcand) port. Faults: ``node.emulator``'s methods, as the UR emulator's.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from emulators.control import ControlQueue
from emulators.ridgeback.config import (
    DEFAULT_RATE_HZ,
    RidgebackEmulatorConfig,
)
from emulators.ridgeback.emulator import RidgebackEmulator
from emulators.ridgeback.wheel_source import PlantWheelSource
from htmpc_stack.launch import node_main
from htmpc_stack.messages import BaseTwistCommand, PlantBaseState
from htmpc_stack.node import Node, NodeConfig
from stackbase.errors import SettingError
from stackbase.settings import same_as


@dataclass(frozen=True, kw_only=True)
class RidgebackEmulatorNodeConfig(NodeConfig):
    """The Puma drivers' emulator node: a :class:`RidgebackEmulatorConfig` on simplant's base."""

    rate_hz: float = DEFAULT_RATE_HZ  # [Hz] the control tick
    slcan_port: int | None = same_as(RidgebackEmulatorConfig, "slcan_port")
    socketcand_port: int | None = same_as(RidgebackEmulatorConfig, "socketcand_port")
    can_channel: str = same_as(RidgebackEmulatorConfig, "can_channel")
    setpoint_timeout_s: float = same_as(RidgebackEmulatorConfig, "setpoint_timeout_s")
    feedback: str = same_as(RidgebackEmulatorConfig, "feedback")
    stream_rate_hz: float = same_as(RidgebackEmulatorConfig, "stream_rate_hz")
    status_stream_rate_hz: float = same_as(RidgebackEmulatorConfig, "status_stream_rate_hz")

    def _check(self) -> None:
        if self.slcan_port is None and self.socketcand_port is None:
            raise SettingError("slcan_port", "and socketcand_port are both null: the bus would have no server")
        self.emulator_config()  # the emulator's own checks (SettingError naming the setting)

    def emulator_config(self) -> RidgebackEmulatorConfig:
        return RidgebackEmulatorConfig(slcan_port=self.slcan_port, socketcand_port=self.socketcand_port,
                                       can_channel=self.can_channel, rate_hz=self.rate_hz,
                                       setpoint_timeout_s=self.setpoint_timeout_s, feedback=self.feedback,
                                       stream_rate_hz=self.stream_rate_hz,
                                       status_stream_rate_hz=self.status_stream_rate_hz)


class RidgebackEmulatorNode(Node):
    """The emulated Puma drivers, ticked by the node's runner, moving simplant's base."""

    def __init__(self, config: RidgebackEmulatorNodeConfig) -> None:
        super().__init__(config)
        command = self.publisher(self.keys.plant_cmd_base, BaseTwistCommand, express=True)
        state = self.subscribe(self.keys.plant_state_base, PlantBaseState)
        self.emulator = RidgebackEmulator(config.emulator_config(), PlantWheelSource(command, state))
        try:
            self.emulator.start(clock=False)
        except BaseException:
            self.close()
            raise
        self._controls = ControlQueue(self)

    def step(self) -> None:
        self._controls.apply_pending(self.emulator.apply_control)
        self.emulator.step()

    def on_shutdown(self) -> None:
        self.emulator.close()


def main(argv: list[str] | None = None) -> int:
    return node_main("Emulated Ridgeback Puma motor drivers (CAN) on simplant's base", "ridgeback_emulator",
                     RidgebackEmulatorNodeConfig, RidgebackEmulatorNode, argv)


if __name__ == "__main__":
    sys.exit(main())
