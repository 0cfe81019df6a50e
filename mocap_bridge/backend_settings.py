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
from stackbase.checks import Choice, Integer, Items, Kind, Number, Text
from stackbase.errors import SettingError
from stackbase.settings import Settings, setting

RENAMED: Final = MappingProxyType({
    "natnet_host": ("natnet", "host"), "natnet_command_port": ("natnet", "command_port"),
    "natnet_version": ("natnet", "version"), "vrpn_host": ("vrpn", "host"), "vrpn_port": ("vrpn", "port")})
"""The flat settings of before the sections whose names changed in them: (backend, new name)."""


@dataclass(frozen=True)
class UnicastHost(Kind):
    """A capture server's host name or unicast IP address; a multicast or broadcast address is refused (the
    bridge talks to one server, unicast)."""

    type_name = "host"

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> str:
        if not isinstance(value, str) or not value.strip() or any(c.isspace() for c in value):
            raise self.fail(name, value)
        try:
            address = ipaddress.ip_address(value)
        except ValueError:
            return value  # a host name
        if address.is_multicast or value == "255.255.255.255":
            raise SettingError(name, f"{value}: a multicast or broadcast address; the bridge connects unicast to one "
                                     "server (give the server's own address)")
        return value

    def expected(self) -> str:
        return "the capture server's host name or IP address"

    def bounds(self) -> str:
        return "unicast"


BODY = Text(r"(?s).*\S.*", "not blank")
PORT = Integer(lo=1, hi=65535)


@dataclass(frozen=True, kw_only=True)
class SimSettings(BackendSettings, Settings):
    """The ``sim`` backend's: simplant's true poses, with noise and latency if asked."""

    position_noise_std_m: float = setting(Number(lo=0.0, unit="m"), 0.0, "standard deviation of the position noise")
    orientation_noise_std_rad: float = setting(Number(lo=0.0, unit="rad"), 0.0,
                                               "standard deviation of the orientation noise")
    latency_s: float = setting(Number(lo=0.0, unit="s"), 0.0, "latency from capture to publication")
    seed: int = setting(Integer(lo=0), 0, "seed of the noise")

    @property
    def latency_ns(self) -> int:
        """Capture-to-publication latency [ns]."""
        return round(self.latency_s * 1e9)


@dataclass(frozen=True, kw_only=True)
class CaptureSettings(BackendSettings, Settings):
    """What a capture system's backend shares (:class:`NatNetSettings`, :class:`VrpnSettings`)."""

    base_body: str = setting(BODY, "base", "the rigid body that is the robot's base (its planar pose goes on "
                                           "state/base/pose)")
    bodies: tuple[str, ...] = setting(Items(BODY), (), "the other rigid bodies, published on mocap/bodies/<name> "
                                                       "(empty: every body the system streams)")
    stale_after_s: float = setting(Number(lo=0.0, lo_open=True, unit="s"), 0.1,
                                   "a body not updated for this long counts as lost")
    up_axis: str = setting(Choice(UP_AXES), "z", "the capture system's up axis (poses are converted once to the "
                                                 "stack's z-up world, mocap_bridge.axes)")
    host: str = setting(UnicastHost(), "127.0.0.1", "the server's address (unicast)")

    def _check(self) -> None:
        if self.base_body in self.bodies:
            raise SettingError("bodies", f"{list(self.bodies)!r}: {self.base_body!r} is the base_body; list only "
                                         "the other bodies")


@dataclass(frozen=True, kw_only=True)
class NatNetSettings(CaptureSettings):
    """The ``natnet`` backend's (OptiTrack Motive, unicast, never multicast): as :class:`CaptureSettings`, with
    up_axis ``y`` by default (Motive's)."""

    up_axis: str = "y"
    command_port: int = setting(PORT, 1510, "Motive's command port")
    version: str = setting(Text(), "4.1", "the bitstream asked for: 3.0, 3.1, 4.0, 4.1 or server, whatever Motive "
                                          "streams (a server on a newer NatNet is asked for 4.1 and down)")

    def _check(self) -> None:
        super()._check()
        if self.version != "server":
            try:
                parse_version(self.version)
            except (NatNetProtocolError, AttributeError) as error:
                raise SettingError("version", f"{self.version!r}: {error} (or 'server': the version Motive "
                                              "streams)") from None


@dataclass(frozen=True, kw_only=True)
class VrpnSettings(CaptureSettings):
    """The ``vrpn`` backend's: as :class:`CaptureSettings` (up_axis ``z`` by default, Vicon's convention; ``y`` for
    Motive's VRPN output in its default Y-up setting); the trackers it subscribes to are base_body and bodies, by
    name."""

    port: int = setting(PORT, 3883, "the server's TCP port (VRPN's default)")
