"""The bridge's ``natnet`` backend against the emulated Motive, in-process: bodies by name, the y-up
conversion, tracking loss, staleness, a restarted server; its settings; the plant body source."""

from __future__ import annotations

import logging
import math
import socket
import time
import types
from collections.abc import Callable, Iterator

import pytest

from emulators.mocap.natnet_server import NatNetServer
from emulators.mocap.plant_source import PlantBodySource
from emulators.mocap.source import RigidBodySample, StaticBodySource
from htmpc_stack.messages import PlantBaseState, TrackedBody
from mocap_bridge.backend import MOCAP_BACKENDS
from mocap_bridge.backend_settings import NatNetSettings
from mocap_bridge.config import MocapConfig
from mocap_bridge.frame import MocapFrame
from mocap_bridge.natnet_backend import NatNetMocapBackend
from protocols.natnet.packets import (
    MessageId,
    NatNetSender,
    ServerInfo,
    decode_packet,
    decode_string,
    encode_response,
    encode_server_info,
)
from stackbase.errors import ConfigError

YAW = -2.1
Q_YAW = (0.0, 0.0, math.sin(YAW / 2), math.cos(YAW / 2))
TILTED = (0.1, -0.2, 0.3, math.sqrt(1 - 0.14))
SCENE = [RigidBodySample("base", 3, (1.25, -0.5, 0.3), Q_YAW),
         RigidBodySample("person", 5, (3.0, 2.0, 1.7), TILTED),
         RigidBodySample("cart", 9, (-1.0, 0.5, 0.4), (0.0, 0.0, 0.0, 1.0))]
TIMEOUT_S = 15.0


def backend(server: NatNetServer, **settings: object) -> NatNetMocapBackend:
    config = MocapConfig(name="mocap", backend="natnet",
                         backend_settings={"command_port": server.command_port, **settings})
    node = types.SimpleNamespace(log=logging.getLogger("test.natnet"), now_ns=time.time_ns)
    return NatNetMocapBackend(node, config)  # type: ignore[arg-type]


def next_frame(source: NatNetMocapBackend, condition: Callable[[MocapFrame], bool] = lambda f: True) -> MocapFrame:
    deadline = time.monotonic() + TIMEOUT_S
    while time.monotonic() < deadline:
        frame = source.read()
        if frame is not None and condition(frame):
            return frame
        time.sleep(0.005)
    raise AssertionError("no such frame from the natnet backend")


@pytest.fixture
def server() -> Iterator[NatNetServer]:
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, rate_hz=100.0) as running:
        yield running


def test_registered() -> None:
    assert MOCAP_BACKENDS.load("natnet") is NatNetMocapBackend


def test_base_pose_and_bodies_by_name(server: NatNetServer) -> None:
    client = backend(server)
    try:
        frame = next_frame(client, lambda f: f.base is not None)
    finally:
        client.close()
    assert client.body_names == {3: "base", 5: "person", 9: "cart"}
    x, y, yaw = frame.base
    assert (x, y) == pytest.approx((1.25, -0.5), abs=1e-6) and yaw == pytest.approx(YAW, abs=1e-6)
    assert set(frame.bodies) == {"person", "cart"} and frame.lost == ()
    person = frame.bodies["person"]
    assert person.position == pytest.approx((3.0, 2.0, 1.7), abs=1e-6)
    assert person.quaternion == pytest.approx(TILTED, abs=1e-6)


def test_only_the_configured_bodies(server: NatNetServer) -> None:
    client = backend(server, bodies=("cart", "ghost"))
    try:
        frame = next_frame(client, lambda f: f.base is not None)
    finally:
        client.close()
    assert set(frame.bodies) == {"cart"} and frame.lost == ("ghost",)


@pytest.mark.parametrize("server_version", ["3.0", "3.1", "4.0", "4.1"])
@pytest.mark.parametrize("version", ["3.0", "3.1", "4.0", "4.1", "server"])
def test_every_version_and_z_up(server_version: str, version: str) -> None:
    """Every bitstream the bridge asks for that the server can stream (not newer than its own), with the server's
    cameras (from 4.0), a force plate and a device in its MODELDEF (finding 3: before, any of them failed the
    whole MODELDEF before 4.1, so no names and no poses)."""
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, up_axis="z", version=server_version,
                      force_plates=1, devices=1) as served:
        client = backend(served, up_axis="z", version=version)
        try:
            frame = next_frame(client, lambda f: f.base is not None)
        finally:
            client.close()
    expected = server_version if version == "server" or version > server_version else version
    assert client.version[:2] == tuple(int(v) for v in expected.split("."))
    assert frame.base == pytest.approx((1.25, -0.5, YAW), abs=1e-6)
    assert frame.bodies["person"].quaternion == pytest.approx(TILTED, abs=1e-6)


@pytest.mark.parametrize("version", ["4.1", "4.0", "server"])
def test_a_server_newer_than_the_codec_is_asked_for_a_bitstream_the_bridge_decodes(version: str) -> None:
    """Finding 6: SERVERINFO names NatNet 4.2 (a newer Motive); the bridge asks ``Bitstream,4.1`` (or the version
    it is set to) instead of reconnecting forever, then reads the poses."""
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, version="4.2") as served:
        client = backend(served, version=version)
        try:
            frame = next_frame(client, lambda f: f.base is not None)
            assert list(served.clients.values()) == [client.version]
        finally:
            client.close()
    assert client.version[:2] == ((4, 1) if version == "server" else tuple(int(v) for v in version.split(".")))
    assert frame.base == pytest.approx((1.25, -0.5, YAW), abs=1e-6)


def test_a_server_that_refuses_every_bitstream_is_not_reconnected_every_second() -> None:
    """A server on NatNet 5.0 that refuses ``Bitstream,4.1`` ... ``Bitstream,3.0``: the bridge says so and waits
    NEGOTIATION_RETRY_S before it connects again, instead of sending CONNECT every second."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    info = ServerInfo(NatNetSender("Motive", (9, 0, 0, 0), (5, 0, 0, 0)), 10_000_000, 1511, False)
    config = MocapConfig(name="mocap", backend="natnet",
                         backend_settings={"command_port": sock.getsockname()[1], "version": "server"})
    node = types.SimpleNamespace(log=logging.getLogger("test.natnet"), now_ns=time.time_ns)
    client = NatNetMocapBackend(node, config)  # type: ignore[arg-type]
    connects, asked = 0, []
    try:
        deadline = time.monotonic() + 4.0
        while time.monotonic() < deadline:
            try:
                datagram, address = sock.recvfrom(65535)
            except TimeoutError:
                continue
            message_id, payload = decode_packet(datagram)
            if message_id == MessageId.CONNECT:
                connects += 1
                sock.sendto(encode_server_info(info), address)
            elif message_id == MessageId.REQUEST:
                asked.append(decode_string(payload))
                sock.sendto(encode_response(-1), address)
    finally:
        client.close()
        sock.close()
    assert asked[:4] == ["Bitstream,4.1", "Bitstream,4.0", "Bitstream,3.1", "Bitstream,3.0"]
    assert connects == 1 and not client.connected and client.version is None


def test_a_wrong_up_axis_is_visible(server: NatNetServer) -> None:
    """The emulator streams y-up; a backend set to z-up sees the world turned (the setting must match Motive)."""
    client = backend(server, up_axis="z")
    try:
        frame = next_frame(client, lambda f: f.base is not None)
    finally:
        client.close()
    assert frame.base[1] == pytest.approx(0.3, abs=1e-6)  # Motive's y is the world's height


def test_a_body_renamed_or_added_in_motive_is_published_under_its_new_name(server: NatNetServer) -> None:
    """Finding 5: the frames' params bit 1 (tracked models changed) makes the bridge ask for MODELDEF again."""
    client = backend(server)
    try:
        next_frame(client, lambda f: "person" in f.bodies)
        server.rename_body("person", "visitor")
        frame = next_frame(client, lambda f: "visitor" in f.bodies)
        assert "person" not in frame.bodies and client.body_names[5] == "visitor"
        server.add_body("chair", (2.0, 0.0, 0.5))
        frame = next_frame(client, lambda f: "chair" in f.bodies)
        assert frame.bodies["chair"].position == pytest.approx((2.0, 0.0, 0.5), abs=1e-6)
        assert frame.bodies["chair"].quaternion == pytest.approx((0.0, 0.0, 0.0, 1.0), abs=1e-7)
    finally:
        client.close()


def test_tracking_loss_withholds_the_base(server: NatNetServer) -> None:
    client = backend(server)
    try:
        next_frame(client, lambda f: f.base is not None)
        server.set_tracking_lost("base")
        server.set_tracking_lost("person")
        frame = next_frame(client, lambda f: f.base is None)
        assert set(frame.lost) == {"base", "person"} and set(frame.bodies) == {"cart"}
        server.set_tracking_lost("base", False)
        server.set_tracking_lost("person", False)
        frame = next_frame(client, lambda f: f.base is not None and not f.lost)
        assert set(frame.bodies) == {"person", "cart"}
    finally:
        client.close()


def test_stamps_subtract_the_reported_latency() -> None:
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, latency_s=0.05) as served:
        client = backend(served)
        try:
            frame = next_frame(client)
            read_ns = time.time_ns()
        finally:
            client.close()
    assert frame.stamp_ns <= read_ns - 50_000_000 + 1_000  # latency from the frame's stamps (100 ns ticks)


def test_stale_when_the_server_stops_and_back_after_a_restart() -> None:
    first = NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0).start()
    port = first.command_port
    client = backend(first, stale_after_s=0.2)
    try:
        next_frame(client, lambda f: f.base is not None)
        first.close()
        lost = next_frame(client, lambda f: f.base is None)
        assert set(lost.lost) == {"base", "person", "cart"} and not lost.bodies
        assert client.read() is None  # reported once
        with NatNetServer(StaticBodySource(SCENE), command_port=port, data_port=0):
            frame = next_frame(client, lambda f: f.base is not None)  # it connects again by itself
        assert frame.base == pytest.approx((1.25, -0.5, YAW), abs=1e-6)
    finally:
        first.close()
        client.close()


def test_settings() -> None:
    config = NatNetSettings.of(MocapConfig(name="mocap", backend="natnet"))
    assert (config.host, config.command_port, config.version, config.up_axis) == ("127.0.0.1", 1510, "4.1", "y")
    for bad in ({"host": "239.255.42.99"}, {"command_port": 0}, {"version": "2.9"}, {"version": "four"},
                {"up_axis": "x"}):
        with pytest.raises(ConfigError, match=rf"^natnet\.{next(iter(bad))}"):
            MocapConfig(name="mocap", backend="natnet", backend_settings=bad)


class _Fixed:
    def __init__(self, latest: object, by_key: dict[str, object] | None = None) -> None:
        self._latest, self._by_key = latest, by_key or {}

    def get(self) -> object:
        return self._latest

    def by_key(self) -> dict[str, object]:
        return dict(self._by_key)


def test_plant_body_source() -> None:
    empty = PlantBodySource(_Fixed(None), _Fixed(None))  # type: ignore[arg-type]
    assert empty.capture(1) is None
    base = PlantBaseState(stamp_ns=5, seq=0, x=1.0, y=2.0, yaw=0.5, vx=0.0, vy=0.0, wz=0.0)
    person = TrackedBody(stamp_ns=5, seq=0, name="person", position=(1.0, 1.0, 1.7), quaternion=(0.0, 0.0, 0.0, 1.0))
    source = PlantBodySource(_Fixed(base), _Fixed(None, {"k": person}), base_name="rb",  # type: ignore[arg-type]
                             marker_height_m=0.4)
    frame = source.capture(100)
    assert frame is not None and frame.stamp_ns == 100 and frame.number == 0
    assert [(s.name, s.body_id) for s in frame.bodies] == [("rb", 1), ("person", 2)]
    assert frame.bodies[0].position == (1.0, 2.0, 0.4)
    assert frame.bodies[0].quaternion == pytest.approx((0.0, 0.0, math.sin(0.25), math.cos(0.25)))
    assert source.bodies() == [("rb", 1), ("person", 2)]
