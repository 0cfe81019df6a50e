"""The motion-capture backends' own settings (``processes.mocap.settings.<backend>`` of a profile).

``sim``: :class:`SimSettings`; the capture systems, ``natnet`` (OptiTrack Motive) and ``vrpn`` (Vicon Tracker, Motive's
VRPN output): :class:`NatNetSettings` and :class:`VrpnSettings`, both :class:`CaptureSettings`.
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from types import MappingProxyType
from typing import Final

from htmpc_stack.registry import BackendSettings
from mocap_bridge.axes import UP_AXES
from protocols.natnet import NatNetProtocolError
from protocols.natnet.packets import parse_version
from stackbase.checks import choice, integer, non_negative, positive
from stackbase.errors import ConfigError

RENAMED: Final = MappingProxyType({
    "natnet_host": ("natnet", "host"), "natnet_command_port": ("natnet", "command_port"),
    "natnet_version": ("natnet", "version"), "vrpn_host": ("vrpn", "host"), "vrpn_port": ("vrpn", "port")})
"""The flat settings of before the sections whose names changed in them: (backend, new name)."""


def unicast_host(name: str, host: object) -> str:
    """A capture server's host name or unicast IP address; a multicast or broadcast address is refused (the
    bridge talks to one server, unicast)."""
    if not isinstance(host, str) or not host.strip() or any(c.isspace() for c in host):
        raise ConfigError(f"{name} {host!r}: expected the capture server's host name or IP address")
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        return host  # a host name
    if address.is_multicast or host == "255.255.255.255":
        raise ConfigError(f"{name} {host}: a multicast or broadcast address; the bridge connects unicast to one "
                          "server (give the server's own address)")
    return host


@dataclass(frozen=True, kw_only=True)
class SimSettings(BackendSettings):
    """The ``sim`` backend's (simplant's true poses): position_noise_std_m [m], orientation_noise_std_rad [rad],
    latency_s (capture to publication) [s], all 0 by default, and seed for the noise."""

    position_noise_std_m: float = 0.0
    orientation_noise_std_rad: float = 0.0
    latency_s: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        non_negative("position_noise_std_m", self.position_noise_std_m, unit="m")
        non_negative("orientation_noise_std_rad", self.orientation_noise_std_rad, unit="rad")
        non_negative("latency_s", self.latency_s, unit="s")
        integer("seed", self.seed, lo=0)

    @property
    def latency_ns(self) -> int:
        """Capture-to-publication latency [ns]."""
        return round(self.latency_s * 1e9)


@dataclass(frozen=True, kw_only=True)
class CaptureSettings(BackendSettings):
    """What a capture system's backend shares: base_body: the rigid body that is the robot's base (its planar pose
    goes on ``state/base/pose``); bodies: the other rigid bodies published on ``mocap/bodies/<name>`` (empty: every
    body the system streams); stale_after_s: a body not updated for this long counts as lost [s]; up_axis: the
    capture system's up axis, ``y`` or ``z`` (poses are converted once to the stack's z-up world,
    :mod:`mocap_bridge.axes`); host: the server's address (unicast)."""

    base_body: str = "base"
    bodies: tuple[str, ...] = ()
    stale_after_s: float = 0.1
    up_axis: str = "z"
    host: str = "127.0.0.1"

    def __post_init__(self) -> None:
        for name in (self.base_body, *self.bodies):
            if not isinstance(name, str) or not name.strip():
                raise ConfigError(f"rigid body name {name!r}: expected the name the capture system streams")
        if self.base_body in self.bodies:
            raise ConfigError(f"bodies: {self.base_body!r} is the base_body; list only the other bodies")
        positive("stale_after_s", self.stale_after_s, unit="s")
        choice("up_axis", self.up_axis, UP_AXES)
        unicast_host("host", self.host)


@dataclass(frozen=True, kw_only=True)
class NatNetSettings(CaptureSettings):
    """The ``natnet`` backend's (OptiTrack Motive, unicast, never multicast): as :class:`CaptureSettings`, with
    up_axis ``y`` by default (Motive's), and command_port: Motive's command port (1510); version: the bitstream asked
    for: 3.0, 3.1, 4.0, 4.1 (default) or ``server``, whatever Motive streams (a server on a newer NatNet is asked
    for 4.1 and down)."""

    up_axis: str = "y"
    command_port: int = 1510
    version: str = "4.1"

    def __post_init__(self) -> None:
        super().__post_init__()
        integer("command_port", self.command_port, lo=1, hi=65535)
        if self.version != "server":
            try:
                parse_version(self.version)
            except (NatNetProtocolError, AttributeError) as error:
                raise ConfigError(f"version: {error} (or 'server': the version Motive streams)") from None


@dataclass(frozen=True, kw_only=True)
class VrpnSettings(CaptureSettings):
    """The ``vrpn`` backend's: as :class:`CaptureSettings` (up_axis ``z`` by default, Vicon's convention; ``y`` for
    Motive's VRPN output in its default Y-up setting), and port: the server's TCP port (3883, VRPN's default); the
    trackers it subscribes to are base_body and bodies, by name."""

    port: int = 3883

    def __post_init__(self) -> None:
        super().__post_init__()
        integer("port", self.port, lo=1, hi=65535)
