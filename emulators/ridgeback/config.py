"""Settings of the Ridgeback (Puma CAN) emulator, checked at construction."""

from __future__ import annotations

from dataclasses import dataclass

from emulators.ridgeback.puma_device import (
    DEFAULT_BUS_VOLTAGE_V,
    DEFAULT_FREE_SPEED_RPM,
    DEFAULT_SETPOINT_TIMEOUT_S,
    DEFAULT_TEMPERATURE_C,
)
from stackbase.checks import Choice, Integer, Number, OrNone, Text, number
from stackbase.errors import SettingError
from stackbase.settings import Settings, setting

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


PORT_OR_NONE = OrNone(Integer(lo=0, hi=65535))
"""A TCP port on 127.0.0.1 (0: a free one), or None: no such server."""
STREAM_HZ = Number(lo=0.1, hi=1000.0, unit="Hz")
"""A firmware stream's rate; at most the control tick's (checked with it)."""


@dataclass(frozen=True, kw_only=True)
class RidgebackEmulatorConfig(Settings):
    """The Puma drivers' emulator (127.0.0.1 only): the bus's TCP servers (both may run, on the one bus) and the
    firmware's behaviour."""

    host: str = setting(Choice(("127.0.0.1", "localhost")), "127.0.0.1", "the servers' address (loopback only)")
    slcan_port: int | None = setting(PORT_OR_NONE, DEFAULT_SLCAN_PORT,
                                     "the bus's SLCAN-over-TCP server (0: a free port, null: none)")
    socketcand_port: int | None = setting(PORT_OR_NONE, None,
                                          "the bus's socketcand server (0: a free port, null: none)")
    can_channel: str = setting(Text(r"[^\W\d]\w*", "naming a channel, such as can0"), "can0",
                               "the channel name a socketcand client opens")
    rate_hz: float = setting(Number(lo=1.0, hi=1000.0, unit="Hz"), DEFAULT_RATE_HZ, "the control tick")
    setpoint_timeout_s: float = setting(Number(lo=0.0, lo_open=True, unit="s"), DEFAULT_SETPOINT_TIMEOUT_S,
                                        "each driver's set-point watchdog (at least two control ticks)")
    tau_s: float = setting(Number(lo=0.0, unit="s"), 0.05, "the standalone first-order wheel lag")
    bus_voltage_v: float = setting(Number(lo=0.0, hi=127.0, unit="V"), DEFAULT_BUS_VOLTAGE_V, "the bus voltage")
    temperature_c: float = setting(Number(lo=-40.0, hi=127.0, unit="degC"), DEFAULT_TEMPERATURE_C,
                                   "the drivers' temperature")
    free_speed_rpm: float = setting(Number(lo=0.0, lo_open=True, unit="RPM"), DEFAULT_FREE_SPEED_RPM,
                                    "the motors' free speed")
    feedback: str = setting(Choice(FIRMWARE_FEEDBACK), "streamed",
                            "the firmware's: streamed (speed, position and current sent unrequested every "
                            "1 / stream_rate_hz, the fault status every 1 / status_stream_rate_hz, and answers to "
                            "requests) or polled (answers to requests only)")
    stream_rate_hz: float = setting(STREAM_HZ, DEFAULT_STREAM_RATE_HZ,
                                    "streamed feedback: speed, position and current (1 Hz to rate_hz)")
    status_stream_rate_hz: float = setting(STREAM_HZ, DEFAULT_STATUS_STREAM_RATE_HZ,
                                           "streamed feedback: the fault status (0.1 Hz to rate_hz)")

    def _check(self) -> None:
        number("stream_rate_hz", self.stream_rate_hz, lo=1.0, hi=self.rate_hz, unit="Hz (at most rate_hz)")
        number("status_stream_rate_hz", self.status_stream_rate_hz, lo=0.1, hi=self.rate_hz,
               unit="Hz (at most rate_hz)")
        if self.setpoint_timeout_s < 2.0 / self.rate_hz:
            raise SettingError("setpoint_timeout_s", f"({self.setpoint_timeout_s} s) must be at least two control "
                               f"ticks ({2.0 / self.rate_hz} s)")
