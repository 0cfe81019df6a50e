"""Settings of the UR controller emulator, checked at construction."""

from __future__ import annotations

from dataclasses import dataclass, field

from mm_description.joints import ARM, Q_HOME
from protocols.rtde.protocol import ControllerVersion
from stackbase.checks import boolean, choice, finite_vector, integer, non_negative, number
from stackbase.errors import ConfigError

SERIES = ("cb3", "e-series")

DEFAULT_RATE_HZ = {"cb3": 125.0, "e-series": 500.0}
"""RTDE's maximum output rate per controller generation [Hz]."""

CONTROLLER_VERSIONS = {
    "cb3": ControllerVersion(3, 15, 7, 106331),
    "e-series": ControllerVersion(5, 11, 1, 108318),
}
"""What GET_URCONTROL_VERSION reports (the Dashboard's PolyscopeVersion matches)."""


@dataclass(frozen=True, kw_only=True)
class EmulatorConfig:
    """``rate_hz`` None means the series' RTDE rate (125 Hz CB3, 500 Hz e-Series); a port of 0 picks a free one.

    ``max_protocol``: the highest RTDE protocol version accepted (1 emulates firmware without protocol 2).
    ``remote_control``: an e-Series pendant starts in Remote Control (False: Local mode); a CB3 has no such mode.
    ``controller_version``: what GET_URCONTROL_VERSION reports (None: the series', :data:`CONTROLLER_VERSIONS`),
    e.g. a PolyScope X 10.x at the e-Series rate.
    """

    host: str = "127.0.0.1"
    rtde_port: int = 30004
    dashboard_port: int = 29999
    secondary_port: int = 30002
    series: str = "cb3"
    rate_hz: float | None = None
    q0: tuple[float, ...] = field(default_factory=lambda: tuple(float(q) for q in Q_HOME[ARM]))
    tau_s: float = 0.02
    program_name: str = "htmpc_rtde.urp"
    unlock_delay_s: float = 5.0
    max_protocol: int = 2
    remote_control: bool = True
    controller_version: ControllerVersion | None = None

    def __post_init__(self) -> None:
        choice("host", self.host, ("127.0.0.1", "localhost"))
        integer("rtde_port", self.rtde_port, lo=0, hi=65535)
        integer("dashboard_port", self.dashboard_port, lo=0, hi=65535)
        integer("secondary_port", self.secondary_port, lo=0, hi=65535)
        choice("series", self.series, SERIES)
        if self.rate_hz is not None:
            number("rate_hz", self.rate_hz, lo=1.0, hi=1000.0, unit="Hz")
        object.__setattr__(self, "q0", finite_vector("q0", self.q0, 6, unit="rad"))
        non_negative("tau_s", self.tau_s, unit="s")
        non_negative("unlock_delay_s", self.unlock_delay_s, unit="s")
        integer("max_protocol", self.max_protocol, lo=1, hi=2)
        boolean("remote_control", self.remote_control)
        if not self.remote_control and self.series == "cb3":
            raise ConfigError("remote_control: false needs series: e-series (a CB3 has no Local/Remote mode)")

    @property
    def control_rate_hz(self) -> float:
        """The control tick and the highest RTDE output rate [Hz]."""
        return self.rate_hz if self.rate_hz is not None else DEFAULT_RATE_HZ[self.series]

    @property
    def reported_version(self) -> ControllerVersion:
        return self.controller_version or CONTROLLER_VERSIONS[self.series]
