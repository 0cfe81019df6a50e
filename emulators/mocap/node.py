"""The mocap emulator as a stack process on simplant: ``python -m emulators.mocap.node --profile FILE``.

A :class:`~htmpc_stack.node.Node` that serves simplant's base (``plant/state/base``) and bodies
(``plant/bodies/*``) through :class:`~emulators.mocap.plant_source.PlantBodySource` over the configured
``protocols``: ``natnet`` (:class:`~emulators.mocap.natnet_server.NatNetServer`) and/or ``vrpn``
(``emulators.mocap.vrpn_server.VrpnServer``, imported only when configured). The servers run their own
threads; the node's tick only reports status. The bridge then runs with ``backend: natnet`` (or ``vrpn``).
"""

from __future__ import annotations

import importlib
import math
import sys
from dataclasses import dataclass
from typing import Any

from emulators.control import ControlQueue
from emulators.mocap.motive_axes import UP_AXES
from emulators.mocap.natnet_server import NatNetServer
from emulators.mocap.plant_source import PlantBodySource
from htmpc_stack.launch import node_main
from htmpc_stack.messages import PlantBaseState, TrackedBody
from htmpc_stack.node import Node, NodeConfig
from protocols.natnet import NatNetProtocolError
from protocols.natnet.packets import parse_version
from stackbase.checks import choice, integer, non_negative, number
from stackbase.errors import ConfigError

PROTOCOLS = ("natnet", "vrpn")


@dataclass(frozen=True, kw_only=True)
class MocapEmulatorConfig(NodeConfig):
    """protocols: which servers to run (``natnet``, ``vrpn``); rate_hz: the capture rate [Hz] (120, Motive's
    default; also the node's status tick); natnet_command_port (1510), natnet_data_port (1511), vrpn_port
    (3883): ports on 127.0.0.1 (0: a free one); natnet_version: the bitstream streamed to clients that do not
    ask for one (3.0, 3.1, 4.0, 4.1); up_axis: ``y`` (Motive's default) or ``z``; latency_s: capture to send
    [s]; dropout: probability that a frame is not sent; seed: of the dropout; base_body: the base's rigid body
    name; base_marker_height_m: the z of the base's body [m]; lost: bodies streamed untracked from the start;
    natnet_cameras: camera descriptions in NatNet 4.x MODELDEF (4); vrpn_up_axis: the VRPN server's up axis,
    ``z`` (Vicon's, the default) or ``y`` (Motive's VRPN output in its default y-up setting)."""

    rate_hz: float = 120.0
    protocols: tuple[str, ...] = ("natnet",)
    natnet_command_port: int = 1510
    natnet_data_port: int = 1511
    vrpn_port: int = 3883
    natnet_version: str = "4.1"
    up_axis: str = "y"
    latency_s: float = 0.0
    dropout: float = 0.0
    seed: int = 0
    base_body: str = "base"
    base_marker_height_m: float = 0.0
    lost: tuple[str, ...] = ()
    natnet_cameras: int = 4
    vrpn_up_axis: str = "z"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "protocols", tuple(self.protocols))
        object.__setattr__(self, "lost", tuple(self.lost))
        if not self.protocols:
            raise ConfigError("protocols: name at least one of natnet, vrpn")
        for protocol in self.protocols:
            choice("protocols", protocol, PROTOCOLS)
        if len(set(self.protocols)) != len(self.protocols):
            raise ConfigError(f"protocols: {list(self.protocols)} names one twice")
        number("rate_hz", self.rate_hz, lo=1.0, hi=1000.0, unit="Hz")
        for name in ("natnet_command_port", "natnet_data_port", "vrpn_port"):
            integer(name, getattr(self, name), lo=0, hi=65535)
        try:
            parse_version(self.natnet_version)
        except (NatNetProtocolError, AttributeError) as error:
            raise ConfigError(f"natnet_version: {error}") from None
        choice("up_axis", self.up_axis, UP_AXES)
        choice("vrpn_up_axis", self.vrpn_up_axis, UP_AXES)
        integer("natnet_cameras", self.natnet_cameras, lo=0, hi=64)
        non_negative("latency_s", self.latency_s, unit="s")
        number("dropout", self.dropout, lo=0.0, hi=1.0)
        if self.dropout >= 1.0:
            raise ConfigError("dropout: must be < 1 (a probability of losing a frame)")
        integer("seed", self.seed, lo=0)
        number("base_marker_height_m", self.base_marker_height_m, lo=-10.0, hi=10.0, unit="m")
        for name in (self.base_body, *self.lost):
            if not isinstance(name, str) or not name.strip():
                raise ConfigError(f"rigid body name {name!r}: expected a non-empty name")


class MocapEmulatorNode(Node):
    """The emulated capture system(s), serving simplant's poses on loopback."""

    config: MocapEmulatorConfig

    def __init__(self, config: MocapEmulatorConfig) -> None:
        super().__init__(config)
        base = self.subscribe(self.keys.plant_state_base, PlantBaseState)
        bodies = self.subscribe(self.keys.all_plant_bodies, TrackedBody)
        self.source = PlantBodySource(base, bodies, base_name=config.base_body,
                                      marker_height_m=config.base_marker_height_m)
        self.servers: list[Any] = []
        try:
            if "natnet" in config.protocols:
                self.natnet = NatNetServer(self.source, command_port=config.natnet_command_port,
                                           data_port=config.natnet_data_port, rate_hz=config.rate_hz,
                                           latency_s=config.latency_s, dropout=config.dropout, seed=config.seed,
                                           up_axis=config.up_axis, version=config.natnet_version, lost=config.lost,
                                           cameras=config.natnet_cameras, clock_ns=self.now_ns, log=self.log)
                self.servers.append(self.natnet.start())
            if "vrpn" in config.protocols:
                vrpn = importlib.import_module("emulators.mocap.vrpn_server")
                server = vrpn.VrpnServer(self.source, host="127.0.0.1", port=config.vrpn_port, rate_hz=config.rate_hz,
                                         up_axis=config.vrpn_up_axis)
                server.start()
                self.servers.append(server)
        except BaseException:
            self.on_shutdown()
            self.close()
            raise
        self._controls = ControlQueue(self)

    def step(self) -> None:
        """The servers stream on their own threads; the tick applies the fault commands sent to the node."""
        self._controls.apply_pending(self.apply_control)

    def apply_control(self, line: str) -> str:
        """A fault or a change in words (``htmpc-stack inject``): ``lose NAME`` (the capture system stops tracking
        the rigid body ``NAME``: NatNet streams it flagged untracked, VRPN stops reporting it), ``regain NAME``,
        and on NatNet ``rename OLD NEW`` (a body renamed in Motive) or ``add NAME X Y Z`` (a level body added at
        world position [m]): MODELDEF changes and frames flag "tracked models changed"."""
        usage = "lose NAME | regain NAME | rename OLD NEW | add NAME X Y Z"
        match line.split():
            case ["lose" | "regain" as verb, name]:
                for server in self.servers:
                    if hasattr(server, "set_tracking_lost"):
                        server.set_tracking_lost(name, verb == "lose")
                    else:
                        (server.lose if verb == "lose" else server.regain)(name)
                return f"ok: {verb} {name}"
            case ["rename", old, new] if "natnet" in self.config.protocols:
                try:
                    self.natnet.rename_body(old, new)
                except ValueError as error:
                    return f"error: {error}"
                return f"ok: rename {old} {new}"
            case ["add", name, x, y, z] if "natnet" in self.config.protocols:
                try:
                    position = (float(x), float(y), float(z))
                    if not all(math.isfinite(v) for v in position):
                        raise ValueError(f"position {position}: expected finite numbers [m]")
                    body_id = self.natnet.add_body(name, position)
                except ValueError as error:
                    return f"error: {error}"
                return f"ok: add {name} (id {body_id})"
            case _:
                return f"error: unknown control {line.strip()!r}: {usage} (rename and add on NatNet only)"

    def on_shutdown(self) -> None:
        for server in reversed(self.servers):
            server.close()
        self.servers = []


def main(argv: list[str] | None = None) -> int:
    return node_main("Emulated motion-capture system on simplant", "mocap_emulator", MocapEmulatorConfig,
                     MocapEmulatorNode, argv)


if __name__ == "__main__":
    sys.exit(main())
