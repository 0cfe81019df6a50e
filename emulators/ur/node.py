"""The UR controller emulator as a stack process on simplant's arm: ``python -m emulators.ur.node --profile FILE``.

A :class:`~htmpc_stack.node.Node` whose tick is the emulator's control tick (``start(clock=False)`` and one
:meth:`UREmulator.step` per tick at ``rate_hz``), with the joints of simplant's arm
(:class:`PlantJointSource`). With ``power_on`` the arm is powered and its brakes released at start, as an
operator does on the pendant; the driver (backend ``rtde``) then sends its program and drives the arm.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

from emulators.control import ControlQueue
from emulators.ur.config import DEFAULT_RATE_HZ, SERIES, EmulatorConfig
from emulators.ur.emulator import UREmulator
from emulators.ur.plant_joints import PlantJointSource
from htmpc_stack.launch import node_main
from htmpc_stack.messages import ArmJointState, ArmJointVelocityCommand
from htmpc_stack.node import Node, NodeConfig
from stackbase.checks import Boolean, choice
from stackbase.settings import same_as, setting


@dataclass(frozen=True, kw_only=True)
class URControllerNodeConfig(NodeConfig):
    """The UR controller emulator node: an :class:`EmulatorConfig` on simplant's arm; ``htmpc-stack inject
    ur_emulator remote`` switches an e-Series pendant between Local and Remote Control."""

    rate_hz: float = 0.0  # 0: the series' rate
    series: str = same_as(EmulatorConfig, "series")
    rtde_port: int = same_as(EmulatorConfig, "rtde_port")
    dashboard_port: int = same_as(EmulatorConfig, "dashboard_port")
    secondary_port: int = same_as(EmulatorConfig, "secondary_port")
    power_on: bool = setting(Boolean(), True, "power the arm and release its brakes at start")
    unlock_delay_s: float = same_as(EmulatorConfig, "unlock_delay_s")
    remote_control: bool = same_as(EmulatorConfig, "remote_control")

    def __post_init__(self) -> None:
        choice("series", self.series, SERIES)
        if self.rate_hz == 0.0:
            object.__setattr__(self, "rate_hz", DEFAULT_RATE_HZ[self.series])
        super().__post_init__()

    def _check(self) -> None:
        self.emulator_config()  # the emulator's own checks (SettingError naming the setting)

    def emulator_config(self) -> EmulatorConfig:
        return EmulatorConfig(rtde_port=self.rtde_port, dashboard_port=self.dashboard_port,
                              secondary_port=self.secondary_port, series=self.series, rate_hz=self.rate_hz,
                              unlock_delay_s=self.unlock_delay_s, remote_control=self.remote_control)


MAX_CATCH_UP_TICKS = 50
"""Most control ticks run at once after a stall (0.4 s at 125 Hz)."""


class URControllerNode(Node):
    """The emulated UR controller, ticked by the node's runner, moving simplant's arm."""

    def __init__(self, config: URControllerNodeConfig) -> None:
        super().__init__(config)
        emulator_config = config.emulator_config()
        command = self.publisher(self.keys.plant_cmd_arm, ArmJointVelocityCommand, express=True)
        state = self.subscribe(self.keys.plant_state_arm, ArmJointState)
        self.emulator = UREmulator(emulator_config, PlantJointSource(command, state, emulator_config.q0))
        try:
            self.emulator.start(clock=False)
        except BaseException:
            self.close()
            raise
        if config.power_on:
            self.emulator.controller.power_on()
            self.emulator.controller.brake_release()
        self._controls = ControlQueue(self)
        self._start_s: float | None = None

    def step(self) -> None:
        """The control ticks due by the wall clock since the first: a real controller's clock never falls
        behind, so after a stall of this process the missed ticks are run at once (at most
        :data:`MAX_CATCH_UP_TICKS`), keeping ``timestamp`` on RTDE in step with real time."""
        self._controls.apply_pending(self.emulator.apply_control)
        now = time.monotonic()
        if self._start_s is None:
            self._start_s = now - self.emulator.dt_s * self.emulator.tick_count
        due = int((now - self._start_s) / self.emulator.dt_s) + 1 - self.emulator.tick_count
        if due > MAX_CATCH_UP_TICKS:  # a long stall: the time beyond the cap is lost, not burst out
            self._start_s += (due - MAX_CATCH_UP_TICKS) * self.emulator.dt_s
            due = MAX_CATCH_UP_TICKS
        if due > 0:
            self.emulator.step(due)

    def on_shutdown(self) -> None:
        self.emulator.close()


def main(argv: list[str] | None = None) -> int:
    return node_main("Emulated UR controller on simplant's arm", "ur_emulator", URControllerNodeConfig,
                     URControllerNode, argv)


if __name__ == "__main__":
    sys.exit(main())
