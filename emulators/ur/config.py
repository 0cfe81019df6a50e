"""Settings of the UR controller emulator, checked at construction."""

from __future__ import annotations

from dataclasses import dataclass

from mm_description.joints import ARM, Q_HOME
from protocols.rtde.protocol import ControllerVersion
from stackbase.checks import Boolean, Choice, Integer, Number, OrNone, Text, Vector
from stackbase.errors import SettingError
from stackbase.settings import Settings, setting

SERIES = ("cb3", "e-series")

DEFAULT_RATE_HZ = {"cb3": 125.0, "e-series": 500.0}
"""RTDE's maximum output rate per controller generation [Hz]."""

CONTROLLER_VERSIONS = {
    "cb3": ControllerVersion(3, 15, 7, 106331),
    "e-series": ControllerVersion(5, 11, 1, 108318),
}
"""What GET_URCONTROL_VERSION reports (the Dashboard's PolyscopeVersion matches)."""


PORT = Integer(lo=0, hi=65535)
"""A TCP port on 127.0.0.1; 0 picks a free one."""


@dataclass(frozen=True, kw_only=True)
class EmulatorConfig(Settings):
    """The UR controller emulator's settings (127.0.0.1 only)."""

    host: str = setting(Choice(("127.0.0.1", "localhost")), "127.0.0.1", "the servers' address (loopback only)")
    rtde_port: int = setting(PORT, 30004, "RTDE port (0: a free one)")
    dashboard_port: int = setting(PORT, 29999, "Dashboard server port (0: a free one)")
    secondary_port: int = setting(PORT, 30002, "secondary interface port, URScript (0: a free one)")
    series: str = setting(Choice(SERIES), "cb3", "the controller generation")
    rate_hz: float | None = setting(OrNone(Number(lo=1.0, hi=1000.0, unit="Hz")), None,
                                    "the control tick; null: the series' RTDE rate (125 Hz CB3, 500 Hz e-Series)")
    q0: tuple[float, ...] = setting(Vector(6, unit="rad"), factory=lambda: tuple(float(q) for q in Q_HOME[ARM]),
                                    doc="the arm's joint positions at start")
    tau_s: float = setting(Number(lo=0.0, unit="s"), 0.02, "the joints' first-order lag")
    program_name: str = setting(Text(), "htmpc_rtde.urp", "the program the Dashboard reports loaded")
    unlock_delay_s: float = setting(Number(lo=0.0, unit="s"), 5.0,
                                    "how long after a protective stop it may be unlocked")
    max_protocol: int = setting(Integer(lo=1, hi=2), 2,
                                "the highest RTDE protocol version accepted (1 emulates firmware without protocol 2)")
    remote_control: bool = setting(Boolean(), True,
                                   "an e-Series pendant starts in Remote Control (false: Local mode); a CB3 has "
                                   "no such mode")
    controller_version: ControllerVersion | None = None
    """What GET_URCONTROL_VERSION reports (None: the series', :data:`CONTROLLER_VERSIONS`), e.g. a PolyScope X
    10.x at the e-Series rate."""

    def _check(self) -> None:
        if not self.remote_control and self.series == "cb3":
            raise SettingError("remote_control", "false needs series: e-series (a CB3 has no Local/Remote mode)")

    @property
    def control_rate_hz(self) -> float:
        """The control tick and the highest RTDE output rate [Hz]."""
        return self.rate_hz if self.rate_hz is not None else DEFAULT_RATE_HZ[self.series]

    @property
    def reported_version(self) -> ControllerVersion:
        return self.controller_version or CONTROLLER_VERSIONS[self.series]
