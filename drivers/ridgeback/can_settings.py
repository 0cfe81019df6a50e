"""Settings of the Ridgeback's ``can`` backend (``processes.ridgeback.settings.can`` of a profile)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Final

from drivers.ridgeback.wiring import ENCODER_COUNTS, GEAR_RATIO
from htmpc_stack.registry import BackendSettings
from mm_description.geometry import WHEEL_LEVER_M, WHEEL_RADIUS_M
from stackbase.checks import boolean, choice, finite_vector, integer, number, positive
from stackbase.errors import ConfigError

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


@dataclass(frozen=True, kw_only=True)
class CanSettings(BackendSettings):
    """The ``can`` backend's settings: ``settings: {backend: can, can: {interface: socketcan, channel: can0}}``
    (the four Puma motor drivers on CAN through python-can; docs/RIDGEBACK_CAN.md).

    interface: python-can's interface (``socketcan`` on the robot, where the MCU's SLCAN-over-UDP bridge
    appears as ``can0``; ``slcan_tcp``, the project's SLCAN-over-TCP reader, or ``socketcand`` against an emulated
    bus); one of python-can's ``can.interfaces.VALID_INTERFACES`` or ``slcan_tcp``. channel: the interface's
    channel (``can0``; ``socket://HOST:PORT`` for ``slcan``/``slcan_tcp``). bitrate: the bus bit rate [bit/s]
    (1000000, the Ridgeback's 1 Mbit/s; an interface that cannot set it, such as ``socketcan``, ignores it).
    options: further keyword arguments of ``can.Bus`` (e.g. ``{host: 127.0.0.1, port: 29536}`` for
    ``socketcand``, ``{sleep_after_open: 0}`` for ``slcan``); empty by default; not ``interface``, ``channel`` or
    ``bitrate``.
    status_rate_hz: the backend's cycle [Hz] (25, Clearpath's: ``ridgeback_base.cpp:111``): each cycle it requests
    every wheel's power flag and whatever feedback it polls, sends the next configuration step of the drivers being
    configured, and the wheels' set-points go out at most once a cycle; 1..100. feedback: how the speed, position
    and fault status of each wheel arrive: ``polled`` (requested each cycle), ``streamed`` (never requested: the
    firmware sends them, as Clearpath's driver expects; only the power flag is requested) or ``auto`` (the default:
    each value of each wheel is requested until it is seen arriving unrequested, and again if it stops arriving).
    wheel_timeout_s: a wheel driver that has not answered a request sent this long ago is a fault [s] (0.2); at
    least two cycles; the frames are aged from their arrival on the bus where the interface stamps it.
    on_power_reset: a driver's power flag set (it restarted and lost its configuration): ``reconfigure`` (the
    default, as Clearpath's driver: every driver is configured again and commanding carries on) or ``fault``.
    speed_gains: the drivers' speed-loop gains P, I, D written at configuration ([0.1, 0.01, 0.0], the real Puma
    node's defaults); each in [0, 32767]. encoder_counts: encoder lines per motor revolution written at
    configuration (1024, ``ridgeback_hardware.cpp:51``). gear_ratio: motor revolutions per wheel revolution (34.97,
    ``ridgeback_hardware.cpp:50`` and the ROS 2 r100 ``control.yaml:79``). wheel_radius_m: the mecanum wheel radius
    [m] (0.0759, the description's; ``ridgeback.urdf.xacro:5``, r100 ``control.yaml:23``). wheel_lever_m: the
    kinematics' lever k = half wheelbase + half track [m] (0.5945, the description's: the URDF's wheel positions,
    0.319 + 0.2755, and ``ridgeback_control/config/control.yaml:17-18`` (0.638 + 0.551) / 2; the ROS 2 r100
    ``control.yaml:24`` rounds it to 0.59). startup_timeout_s: how long the start may take [s] (30): the bus
    opening (retried every ``reconnect_period_s``) and the four drivers answering and verifying their configuration;
    past it the driver fails to start (:class:`~stackbase.errors.DeviceError` naming the wheels that did not).
    resume_after_fault: after a fault (a wheel's fault status, a silent wheel, an error frame, the bus lost, a restart
    with ``on_power_reset: fault``) the driver re-configures the four drivers and commands
    again once all four answer without a fault (false, the default: it stays stopped until restarted).
    reconnect_period_s: time between attempts to open the bus [s] (1), at start-up and after the bus was lost.
    """

    interface: str = "socketcan"
    channel: str = "can0"
    bitrate: int = 1_000_000
    options: Mapping[str, Any] = field(default_factory=dict)
    status_rate_hz: float = 25.0
    feedback: str = "auto"
    wheel_timeout_s: float = 0.2
    on_power_reset: str = "reconfigure"
    speed_gains: tuple[float, float, float] = DEFAULT_SPEED_GAINS
    encoder_counts: int = ENCODER_COUNTS
    gear_ratio: float = GEAR_RATIO
    wheel_radius_m: float = WHEEL_RADIUS_M
    wheel_lever_m: float = WHEEL_LEVER_M
    startup_timeout_s: float = 30.0
    resume_after_fault: bool = False
    reconnect_period_s: float = 1.0

    def __post_init__(self) -> None:
        self._check_bus()
        number("status_rate_hz", self.status_rate_hz, lo=1.0, hi=100.0, unit="Hz")
        choice("feedback", self.feedback, FEEDBACK_MODES)
        number("wheel_timeout_s", self.wheel_timeout_s, lo=2.0 / self.status_rate_hz, hi=10.0, unit="s")
        choice("on_power_reset", self.on_power_reset, POWER_RESET_POLICIES)
        number("gear_ratio", self.gear_ratio, lo=1.0, hi=1000.0, unit="motor revolutions per wheel revolution")
        number("wheel_radius_m", self.wheel_radius_m, lo=0.01, hi=1.0, unit="m")
        number("wheel_lever_m", self.wheel_lever_m, lo=0.05, hi=5.0, unit="m")
        gains = finite_vector("speed_gains", self.speed_gains, 3)
        if not all(0.0 <= g <= MAX_GAIN for g in gains) or not all(math.isfinite(g) for g in gains):
            raise ConfigError(f"speed_gains {list(self.speed_gains)!r}: expected P, I, D each in [0, {MAX_GAIN:g}]")
        object.__setattr__(self, "speed_gains", gains)
        integer("encoder_counts", self.encoder_counts, lo=1, hi=65535)
        positive("startup_timeout_s", self.startup_timeout_s, unit="s")
        boolean("resume_after_fault", self.resume_after_fault)
        positive("reconnect_period_s", self.reconnect_period_s, unit="s")

    def _check_bus(self) -> None:
        from can.interfaces import VALID_INTERFACES  # python-can is loaded only for the backend that uses it

        if not isinstance(self.interface, str) or self.interface not in VALID_INTERFACES | {SLCAN_TCP}:
            raise ConfigError(f"interface {self.interface!r}: expected {SLCAN_TCP} or one of python-can's "
                              f"{', '.join(sorted(VALID_INTERFACES))}")
        if not isinstance(self.channel, str) or not self.channel.strip():
            raise ConfigError(f"channel {self.channel!r}: expected the interface's channel, e.g. 'can0'")
        integer("bitrate", self.bitrate, lo=10_000, hi=1_000_000, unit="bit/s")
        if not isinstance(self.options, Mapping) or not all(isinstance(k, str) for k in self.options):
            raise ConfigError(f"options {self.options!r}: expected a mapping of can.Bus keyword arguments")
        reserved = sorted(RESERVED_CAN_OPTIONS & set(self.options))
        if reserved:
            raise ConfigError(f"options: {', '.join(reserved)} are settings of their own (interface, channel, "
                              "bitrate)")
        object.__setattr__(self, "options", MappingProxyType(dict(self.options)))

    @property
    def bus_name(self) -> str:
        """The bus for messages: ``socketcan can0``."""
        return f"{self.interface} {self.channel}"
