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
from stackbase.checks import Choice, Integer, Items, Number, Text
from stackbase.errors import SettingError
from stackbase.settings import setting

PROTOCOLS = ("natnet", "vrpn")
_PORT = Integer(lo=0, hi=65535)
_BODY = Text(r"(?s).*\S.*", "naming a rigid body")


@dataclass(frozen=True, kw_only=True)
class MocapEmulatorConfig(NodeConfig):
    """The emulated motion-capture system(s) on simplant (servers on 127.0.0.1); ``rate_hz`` is the capture rate
    [Hz] (120, Motive's default; also the node's status tick)."""

    rate_hz: float = 120.0
    protocols: tuple[str, ...] = setting(Items(Choice(PROTOCOLS), min_len=1, max_len=2), ("natnet",),
                                         "which servers to run: natnet, vrpn or both")
    natnet_command_port: int = setting(_PORT, 1510, "NatNet command port (0: a free one)")
    natnet_data_port: int = setting(_PORT, 1511, "NatNet data port (0: a free one)")
    vrpn_port: int = setting(_PORT, 3883, "VRPN port (0: a free one)")
    natnet_version: str = setting(Text(), "4.1", "the bitstream streamed to clients that do not ask for one: a "
                                  "supported version (3.0, 3.1, 4.0, 4.1, or in four numbers, 4.1.0.0)")
    up_axis: str = setting(Choice(UP_AXES), "y", "NatNet's up axis: y (Motive's default) or z")
    latency_s: float = setting(Number(lo=0.0, unit="s"), 0.0, "capture to send")
    dropout: float = setting(Number(lo=0.0, hi=1.0, hi_open=True), 0.0, "probability that a frame is not sent")
    seed: int = setting(Integer(lo=0), 0, "seed of the dropout")
    base_body: str = setting(_BODY, "base", "the base's rigid body name")
    base_marker_height_m: float = setting(Number(lo=-10.0, hi=10.0, unit="m"), 0.0, "the z of the base's body")
    lost: tuple[str, ...] = setting(Items(_BODY), (), "bodies streamed untracked from the start")
    natnet_cameras: int = setting(Integer(lo=0, hi=64), 4, "camera descriptions in NatNet 4.x MODELDEF")
    vrpn_up_axis: str = setting(Choice(UP_AXES), "z",
                                "the VRPN server's up axis: z (Vicon's, the default) or y (Motive's VRPN output in "
                                "its default y-up setting)")

    def _check(self) -> None:
        if len(set(self.protocols)) != len(self.protocols):
            raise SettingError("protocols", f"{list(self.protocols)} names one twice")
        try:
            parse_version(self.natnet_version)
        except (NatNetProtocolError, AttributeError) as error:
            raise SettingError("natnet_version", f"{self.natnet_version!r}: {error}") from None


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
