"""Settings of the Ridgeback's ``can`` backend (``processes.ridgeback.settings.can`` of a profile)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Final

from drivers.ridgeback.wiring import ENCODER_COUNTS, GEAR_RATIO
from htmpc_stack.registry import BackendSettings
from mm_description.geometry import WHEEL_LEVER_M, WHEEL_RADIUS_M
from stackbase.checks import Boolean, Choice, Integer, Kind, Number, Text, Vector, number
from stackbase.errors import SettingError
from stackbase.settings import Settings, setting

DEFAULT_SPEED_GAINS: Final = (0.1, 0.01, 0.0)
"""The real Puma node's speed-loop gains P, I, D (``protocols.puma.sequence.DEFAULT_GAINS``)."""
MAX_GAIN: Final = 32767.0
"""A gain travels as 16.16: it must stay below 32768 to be sent unclipped."""
RESERVED_CAN_OPTIONS: Final = frozenset({"interface", "channel", "bitrate"})
SLCAN_TCP: Final = "slcan_tcp"
"""The project's own interface: SLCAN over TCP read in chunks (:mod:`drivers.ridgeback.slcan_tcp_bus`)."""
FEEDBACK_MODES: Final = ("auto", "streamed", "polled")
"""How the wheels' speed, position and fault status reach the backend (``feedback``)."""
POWER_RESET_POLICIES: Final = ("reconfigure", "fault")
"""What a driver's set power flag does (``on_power_reset``)."""
RENAMED: Final = MappingProxyType({"can_interface": "interface", "can_channel": "channel", "can_bitrate": "bitrate",
                                   "can_options": "options"})
"""The flat settings of before the section, whose names changed in it (the others kept theirs)."""


@dataclass(frozen=True)
class BusOptions(Kind):
    """``options``: further keyword arguments of ``can.Bus``, a mapping with string keys (read-only once checked),
    without the settings of their own (``interface``, ``channel``, ``bitrate``)."""

    type_name = "mapping"

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> Mapping[str, Any]:
        if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
            raise self.fail(name, value)
        reserved = sorted(RESERVED_CAN_OPTIONS & set(value))
        if reserved:
            raise SettingError(name, f"{', '.join(reserved)}: settings of their own (interface, channel, bitrate)")
        return MappingProxyType(dict(value))

    def expected(self) -> str:
        return "a mapping of can.Bus keyword arguments"

    def bounds(self) -> str:
        return "not interface, channel, bitrate"


_POSITIVE_S = Number(lo=0.0, lo_open=True, unit="s")


@dataclass(frozen=True, kw_only=True)
class CanSettings(BackendSettings, Settings):
    """The ``can`` backend's settings: ``settings: {backend: can, can: {interface: socketcan, channel: can0}}``
    (the four Puma motor drivers on CAN through python-can; docs/RIDGEBACK_CAN.md).

    The wheels' frames are aged from their arrival on the bus where the interface stamps it. A fault is a wheel's
    fault status, a silent wheel, an error frame, the bus lost, or a restart with ``on_power_reset: fault``.
    """

    interface: str = setting(Text(), "socketcan",
                             "python-can's interface: socketcan on the robot (the MCU's SLCAN-over-UDP bridge appears "
                             f"as can0), {SLCAN_TCP} (the project's SLCAN-over-TCP reader) or socketcand against an "
                             f"emulated bus; one of python-can's can.interfaces.VALID_INTERFACES or {SLCAN_TCP}")
    channel: str = setting(Text(r"(?s).*\S.*", "not blank"), "can0",
                           "the interface's channel (can0; socket://HOST:PORT for slcan and slcan_tcp)")
    bitrate: int = setting(Integer(lo=10_000, hi=1_000_000, unit="bit/s"), 1_000_000,
                           "the bus bit rate (the Ridgeback's 1 Mbit/s); an interface that cannot set it, such as "
                           "socketcan, ignores it")
    options: Mapping[str, Any] = setting(BusOptions(), factory=dict,
                                         doc="further keyword arguments of can.Bus (e.g. {host: 127.0.0.1, port: "
                                             "29536} for socketcand, {sleep_after_open: 0} for slcan)")
    status_rate_hz: float = setting(Number(lo=1.0, hi=100.0, unit="Hz"), 25.0,
                                    "the backend's cycle (Clearpath's: ridgeback_base.cpp:111): each cycle it requests "
                                    "every wheel's power flag and the feedback it polls, sends the next configuration "
                                    "step, and the set-points go out at most once")
    feedback: str = setting(Choice(FEEDBACK_MODES), "auto",
                            "how each wheel's speed, position and fault status arrive: polled (requested each "
                            "cycle), streamed (never requested: the firmware sends them, as Clearpath's driver "
                            "expects) or auto (each value requested until it is seen arriving unrequested, and again "
                            "if it stops)")
    wheel_timeout_s: float = setting(Number(lo=0.0, hi=10.0, lo_open=True, unit="s"), 0.2,
                                     "a wheel driver that has not answered a request sent this long ago is a fault; "
                                     "at least two cycles")
    on_power_reset: str = setting(Choice(POWER_RESET_POLICIES), "reconfigure",
                                  "a driver's power flag set (it restarted, its configuration lost): reconfigure "
                                  "(as Clearpath's driver: every driver configured again, commanding carries on) or "
                                  "fault")
    speed_gains: tuple[float, float, float] = setting(Vector(3), DEFAULT_SPEED_GAINS,
                                                      f"the drivers' speed-loop gains P, I, D written at "
                                                      f"configuration (the real Puma node's); each in [0, "
                                                      f"{MAX_GAIN:g}]")
    encoder_counts: int = setting(Integer(lo=1, hi=65535), ENCODER_COUNTS,
                                  "encoder lines per motor revolution written at configuration "
                                  "(ridgeback_hardware.cpp:51)")
    gear_ratio: float = setting(Number(lo=1.0, hi=1000.0, unit="motor rev/wheel rev"), GEAR_RATIO,
                                "motor revolutions per wheel revolution (ridgeback_hardware.cpp:50, the ROS 2 r100 "
                                "control.yaml:79)")
    wheel_radius_m: float = setting(Number(lo=0.01, hi=1.0, unit="m"), WHEEL_RADIUS_M,
                                    "the mecanum wheel radius (the description's; ridgeback.urdf.xacro:5, r100 "
                                    "control.yaml:23)")
    wheel_lever_m: float = setting(Number(lo=0.05, hi=5.0, unit="m"), WHEEL_LEVER_M,
                                   "the kinematics' lever k = half wheelbase + half track (the description's: the "
                                   "URDF's wheel positions, 0.319 + 0.2755; ridgeback_control/config/"
                                   "control.yaml:17-18 (0.638 + 0.551) / 2; the ROS 2 r100 control.yaml:24 rounds it "
                                   "to 0.59)")
    startup_timeout_s: float = setting(_POSITIVE_S, 30.0,
                                       "how long the start may take: the bus opening (retried every "
                                       "reconnect_period_s) and the four drivers answering and verifying their "
                                       "configuration; past it a DeviceError naming the wheels that did not")
    resume_after_fault: bool = setting(Boolean(), False,
                                       "after a fault, re-configure the four drivers and command again once all four "
                                       "answer without a fault; false: stay stopped until restarted")
    reconnect_period_s: float = setting(_POSITIVE_S, 1.0,
                                        "time between attempts to open the bus, at start-up and after it was lost")

    def _check(self) -> None:
        from can.interfaces import VALID_INTERFACES  # python-can is loaded only for the backend that uses it

        if self.interface not in VALID_INTERFACES | {SLCAN_TCP}:
            raise SettingError("interface", f"{self.interface!r}: expected {SLCAN_TCP} or one of python-can's "
                                            f"{', '.join(sorted(VALID_INTERFACES))}")
        number("wheel_timeout_s", self.wheel_timeout_s, lo=2.0 / self.status_rate_hz, hi=10.0, unit="s")
        if not all(0.0 <= g <= MAX_GAIN for g in self.speed_gains):
            raise SettingError("speed_gains", f"{list(self.speed_gains)!r}: expected P, I, D each in [0, "
                                              f"{MAX_GAIN:g}]")

    @property
    def bus_name(self) -> str:
        """The bus for messages: ``socketcan can0``."""
        return f"{self.interface} {self.channel}"
