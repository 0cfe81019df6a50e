"""Typed settings of the motion-capture bridge (``processes.mocap.settings`` of a profile)."""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass

from htmpc_stack.node import NodeConfig
from mocap_bridge.axes import UP_AXES
from mocap_bridge.backend import MOCAP_BACKENDS
from protocols.natnet import NatNetProtocolError
from protocols.natnet.packets import parse_version
from stackbase.checks import boolean, choice, integer, non_negative, positive
from stackbase.errors import ConfigError

DEFAULT_UP_AXIS = {"natnet": "y", "vrpn": "z"}
"""The up axis a capture-system backend assumes when the profile names none: Motive's NatNet default (y), VRPN
servers' usual z (Vicon)."""
LOCKSTEP_BACKENDS = ("sim",)
"""The backends that run on the plant's simulated time, so can run in lockstep."""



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
class MocapConfig(NodeConfig):
    """Bridge settings; ``settings: {backend: sim}`` suffices.

    rate_hz: frame rate [Hz]. backend: name in :data:`MOCAP_BACKENDS` (required).
    Capture-system backends (``natnet``, ``vrpn``): base_body: the rigid body that is the robot's base (its
    planar pose goes on ``state/base/pose``); bodies: the other rigid bodies published on ``mocap/bodies/<name>``
    (empty: every body the system streams); stale_after_s: a body not updated for this long counts as lost [s].
    up_axis: the capture system's up axis, ``y`` or ``z`` (poses are converted once to the stack's z-up world,
    :mod:`mocap_bridge.axes`); by default ``y`` for ``natnet`` (Motive's default) and ``z`` for ``vrpn`` (Vicon's
    convention; set ``y`` for Motive's VRPN output in its default Y-up setting).
    The ``vrpn`` backend also takes: vrpn_host (``127.0.0.1``), the VRPN server's address, and vrpn_port (3883,
    VRPN's default), its TCP port; the trackers it subscribes to are base_body and bodies, by name.
    The ``natnet`` backend (OptiTrack Motive, unicast, never multicast) also takes: natnet_host (127.0.0.1),
    natnet_command_port (Motive's command port, 1510) and natnet_version (the bitstream asked for: 3.0, 3.1, 4.0,
    4.1 (default) or ``server``, whatever Motive streams; a server on a newer NatNet is asked for 4.1 and down).
    The ``sim`` backend
    also takes: position_noise_std_m [m], orientation_noise_std_rad [rad], latency_s (capture to
    publication) [s], all 0 by default, and seed for the noise. lockstep (``sim`` only; with simplant in
    lockstep): publish exactly one frame per plant instant as its state arrives, stamped in simulated time,
    instead of the newest frame per tick.
    """

    rate_hz: float = 100.0
    backend: str
    position_noise_std_m: float = 0.0
    orientation_noise_std_rad: float = 0.0
    latency_s: float = 0.0
    seed: int = 0
    lockstep: bool = False
    base_body: str = "base"
    bodies: tuple[str, ...] = ()
    stale_after_s: float = 0.1
    vrpn_host: str = "127.0.0.1"
    vrpn_port: int = 3883
    natnet_host: str = "127.0.0.1"
    natnet_command_port: int = 1510
    natnet_version: str = "4.1"
    up_axis: str = ""

    def __post_init__(self) -> None:
        super().__post_init__()
        MOCAP_BACKENDS.check(self.backend)
        non_negative("position_noise_std_m", self.position_noise_std_m, unit="m")
        non_negative("orientation_noise_std_rad", self.orientation_noise_std_rad, unit="rad")
        non_negative("latency_s", self.latency_s, unit="s")
        integer("seed", self.seed, lo=0)
        boolean("lockstep", self.lockstep)
        for name in (self.base_body, *self.bodies):
            if not isinstance(name, str) or not name.strip():
                raise ConfigError(f"rigid body name {name!r}: expected the name the capture system streams")
        if self.base_body in self.bodies:
            raise ConfigError(f"bodies: {self.base_body!r} is the base_body; list only the other bodies")
        positive("stale_after_s", self.stale_after_s, unit="s")
        unicast_host("vrpn_host", self.vrpn_host)
        unicast_host("natnet_host", self.natnet_host)
        integer("vrpn_port", self.vrpn_port, lo=1, hi=65535)
        integer("natnet_command_port", self.natnet_command_port, lo=1, hi=65535)
        if self.natnet_version != "server":
            try:
                parse_version(self.natnet_version)
            except (NatNetProtocolError, AttributeError) as error:
                raise ConfigError(f"natnet_version: {error} (or 'server': the version Motive streams)") from None
        if self.up_axis == "":
            object.__setattr__(self, "up_axis", DEFAULT_UP_AXIS.get(self.backend, "z"))
        choice("up_axis", self.up_axis, UP_AXES)
        if self.lockstep and self.backend not in LOCKSTEP_BACKENDS:
            names = ", ".join(LOCKSTEP_BACKENDS)
            raise ConfigError(f"lockstep: only the {names} backend runs on simulated time, not {self.backend!r}")

    @property
    def latency_ns(self) -> int:
        """Capture-to-publication latency [ns]."""
        return round(self.latency_s * 1e9)
