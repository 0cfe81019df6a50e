"""Settings of the Ridgeback (Puma CAN) emulator, checked at construction."""

from __future__ import annotations

from dataclasses import dataclass

from emulators.ridgeback.errors import RidgebackEmulatorError
from emulators.ridgeback.puma_device import (
    DEFAULT_BUS_VOLTAGE_V,
    DEFAULT_FREE_SPEED_RPM,
    DEFAULT_SETPOINT_TIMEOUT_S,
    DEFAULT_TEMPERATURE_C,
)
from stackbase.checks import choice, integer, non_negative, number, positive

DEFAULT_SLCAN_PORT = 29537
"""The emulator's SLCAN-over-TCP port (a choice: next to socketcand's 29536)."""
DEFAULT_SOCKETCAND_PORT = 29536
"""socketcand's usual port."""
DEFAULT_RATE_HZ = 100.0
FIRMWARE_FEEDBACK = ("streamed", "polled")
"""The firmware's feedback: sent unrequested (as Clearpath's driver relies on), or only answered to requests."""
DEFAULT_STREAM_RATE_HZ = 50.0
"""How often a streaming driver sends its speed, position and current (an assumption: the rate is not documented)."""
DEFAULT_STATUS_STREAM_RATE_HZ = 10.0
"""How often a streaming driver sends its fault status (an assumption)."""


@dataclass(frozen=True, kw_only=True)
class RidgebackEmulatorConfig:
    """``slcan_port`` / ``socketcand_port``: the TCP servers of the bus (0 = a free port, None = no such
    server; both may run, on the one bus); ``rate_hz``: the control tick; ``setpoint_timeout_s``: each
    driver's set-point watchdog; ``tau_s``: the standalone first-order wheel lag; ``can_channel``: the
    channel name a socketcand client opens; ``feedback``: the firmware's behaviour, ``streamed`` (the default: each
    driver sends its speed, position and current every ``1 / stream_rate_hz`` and its fault status every
    ``1 / status_stream_rate_hz``, unrequested, and answers requests too) or ``polled`` (it answers requests only).
    127.0.0.1 only."""

    host: str = "127.0.0.1"
    slcan_port: int | None = DEFAULT_SLCAN_PORT
    socketcand_port: int | None = None
    can_channel: str = "can0"
    rate_hz: float = DEFAULT_RATE_HZ
    setpoint_timeout_s: float = DEFAULT_SETPOINT_TIMEOUT_S
    tau_s: float = 0.05
    bus_voltage_v: float = DEFAULT_BUS_VOLTAGE_V
    temperature_c: float = DEFAULT_TEMPERATURE_C
    free_speed_rpm: float = DEFAULT_FREE_SPEED_RPM
    feedback: str = "streamed"
    stream_rate_hz: float = DEFAULT_STREAM_RATE_HZ
    status_stream_rate_hz: float = DEFAULT_STATUS_STREAM_RATE_HZ

    def __post_init__(self) -> None:
        choice("host", self.host, ("127.0.0.1", "localhost"))
        for name in ("slcan_port", "socketcand_port"):
            port = getattr(self, name)
            if port is not None:
                integer(name, port, lo=0, hi=65535)
        if not isinstance(self.can_channel, str) or not self.can_channel.isidentifier():
            raise RidgebackEmulatorError(f"can_channel must be a name such as can0, got {self.can_channel!r}")
        number("rate_hz", self.rate_hz, lo=1.0, hi=1000.0, unit="Hz")
        positive("setpoint_timeout_s", self.setpoint_timeout_s, unit="s")
        non_negative("tau_s", self.tau_s, unit="s")
        number("bus_voltage_v", self.bus_voltage_v, lo=0.0, hi=127.0, unit="V")
        number("temperature_c", self.temperature_c, lo=-40.0, hi=127.0, unit="degC")
        positive("free_speed_rpm", self.free_speed_rpm, unit="RPM")
        choice("feedback", self.feedback, FIRMWARE_FEEDBACK)
        number("stream_rate_hz", self.stream_rate_hz, lo=1.0, hi=self.rate_hz, unit="Hz (at most rate_hz)")
        number("status_stream_rate_hz", self.status_stream_rate_hz, lo=0.1, hi=self.rate_hz,
               unit="Hz (at most rate_hz)")
        if self.setpoint_timeout_s < 2.0 / self.rate_hz:
            raise RidgebackEmulatorError(f"setpoint_timeout_s ({self.setpoint_timeout_s} s) must be at least two "
                                         f"control ticks ({2.0 / self.rate_hz} s)")
