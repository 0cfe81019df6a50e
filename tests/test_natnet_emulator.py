"""The emulated Motive NatNet server: connect, model definitions, frames, dropout, tracking loss, version
negotiation; read by an independent client (the ``natnet`` package's NatNetClient, unicast) and over a raw socket."""

from __future__ import annotations

import math
import random
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from natnet import NatNetClient
from natnet.version import Version as TheirVersion

from emulators.mocap.natnet_server import NatNetServer
from emulators.mocap.plant_source import TrajectoryBodySource, TrajectoryFileError
from emulators.mocap.source import RigidBodySample, StaticBodySource
from protocols.natnet.packets import (
    ConnectRequest,
    MessageId,
    NatNetSender,
    decode_frame,
    decode_model_definitions,
    decode_packet,
    decode_response,
    decode_server_info,
    decode_string,
    encode_connect,
    encode_empty,
    encode_message_string,
    encode_request,
)
from stackbase.errors import ConfigError

YAW = 0.8
SCENE = [RigidBodySample("base", 1, (1.25, -0.5, 0.3), (0.0, 0.0, math.sin(YAW / 2), math.cos(YAW / 2))),
         RigidBodySample("person", 2, (3.0, 2.0, 1.7), (0.0, 0.0, 0.0, 1.0))]


@pytest.fixture
def server() -> Iterator[NatNetServer]:
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, rate_hz=100.0) as running:
        yield running


class RawClient:
    """A bare unicast NatNet client on a socket of its own (the test's side of the conversation)."""

    def __init__(self, server: NatNetServer) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(10.0)
        self.address = ("127.0.0.1", server.command_port)

    def send(self, packet: bytes) -> None:
        self.sock.sendto(packet, self.address)

    def receive(self, message_id: int, limit: int = 1000) -> bytes:
        for _ in range(limit):
            got, payload = decode_packet(self.sock.recv(65535))
            if got == message_id:
                return payload
        raise AssertionError(f"no message {message_id} in {limit} packets")

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def raw(server: NatNetServer) -> Iterator[RawClient]:
    client = RawClient(server)
    yield client
    client.close()


def connect(raw: RawClient, version: tuple[int, int, int, int] = (0, 0, 0, 0)) -> tuple[int, int, int, int]:
    raw.send(encode_connect(ConnectRequest(NatNetSender("test"), False, version)))
    return decode_server_info(raw.receive(MessageId.SERVERINFO)).sender.natnet_version


def _world(position: tuple[float, ...], quaternion: tuple[float, ...]) -> tuple[tuple[float, ...], ...]:
    """A Motive y-up pose in the z-up world, by mocap_optitrack's formula (mocap_optitrack@4da94f0
    src/rigid_body_publisher.cpp:61-68): (x, -z, y) and (qx, -qz, qy, qw)."""
    (x, y, z), (qx, qy, qz, qw) = position, quaternion
    return (x, -z, y), (qx, -qz, qy, qw)


def _motive_y_up(position: tuple[float, ...], quaternion: tuple[float, ...]) -> tuple[tuple[float, ...], ...]:
    """A world (z-up) pose as Motive streams it y-up: the inverse of mocap_optitrack's conversion
    (mocap_optitrack@4da94f0 src/rigid_body_publisher.cpp:61-68: world (x, -z, y), (qx, -qz, qy, qw) from
    Motive), so Motive (x, z, -y) and (qx, qz, -qy, qw) from the world."""
    (x, y, z), (qx, qy, qz, qw) = position, quaternion
    return (x, z, -y), (qx, qz, -qy, qw)


def test_the_emulator_streams_what_motive_streams_y_up() -> None:
    """Finding 4: a level body facing the world's +x is at identity in Motive's frame, a yaw is a rotation about
    Motive's +Y, a tilted body converts by the change of basis; positions are (x, z, -y)."""
    tilted = (0.1, -0.2, 0.3, math.sqrt(1 - 0.14))
    scene = [RigidBodySample("level", 1, (1.0, 2.0, 0.5), (0.0, 0.0, 0.0, 1.0)), SCENE[0],
             RigidBodySample("tilted", 3, (0.0, 0.0, 1.0), tilted)]
    with NatNetServer(StaticBodySource(scene), command_port=0, data_port=0) as served:
        client = RawClient(served)
        try:
            version = connect(client)
            frame = decode_frame(client.receive(MessageId.FRAMEOFDATA), version)
        finally:
            client.close()
    level, yawed, tilt = frame.rigid_bodies
    assert level.quaternion == (0.0, 0.0, 0.0, 1.0) and level.position == (1.0, 0.5, -2.0)
    assert yawed.quaternion == pytest.approx((0.0, math.sin(YAW / 2), 0.0, math.cos(YAW / 2)), abs=1e-7)
    expected_position, expected_quaternion = _motive_y_up(scene[2].position, tilted)
    assert tilt.position == pytest.approx(expected_position) and tilt.quaternion == pytest.approx(expected_quaternion)


def test_connect_model_definitions_and_frames(server: NatNetServer, raw: RawClient) -> None:
    version = connect(raw)
    assert version == (4, 1, 0, 0)
    raw.send(encode_empty(MessageId.REQUEST_MODELDEF))
    definitions = decode_model_definitions(raw.receive(MessageId.MODELDEF), version)
    assert [(b.name, b.body_id, b.parent_id) for b in definitions.rigid_bodies] == [("base", 1, -1), ("person", 2, -1)]
    numbers = [decode_frame(raw.receive(MessageId.FRAMEOFDATA), version).frame_number for _ in range(5)]
    assert numbers == sorted(numbers) and len(set(numbers)) == 5
    frame = decode_frame(raw.receive(MessageId.FRAMEOFDATA), version)
    for body, sample in zip(frame.rigid_bodies, SCENE, strict=True):
        position, quaternion = _world(body.position, body.quaternion)
        assert body.tracked and position == pytest.approx(sample.position, abs=1e-6)
        assert quaternion == pytest.approx(sample.quaternion, abs=1e-6)
    assert frame.transmit_ticks >= frame.camera_mid_exposure_ticks > 0
    assert list(server.clients) == [raw.sock.getsockname()]


def _sdk_request(message_id: int, payload: bytes = b"") -> bytes:
    """A request as the SDK's Python samples build it (send_request, whoenig/NatNetSDKCrossplatform@c9d37e4
    samples/PythonClient/NatNetClient.py:2155-2200): int16 id, int16 size, the payload, then one NUL byte that
    the size does not count when there is no payload (REQUEST_MODELDEF, REQUEST_FRAMEOFDATA, KEEPALIVE: size 0);
    CONNECT: 270 bytes ("Ping" at 0, the bitstream version at 265-268) plus the NUL, size 271."""
    size = len(payload) + 1 if payload else 0
    return message_id.to_bytes(2, "little") + size.to_bytes(2, "little") + payload + b"\0"


def test_the_sdk_python_samples_requests_get_modeldef_and_keep_the_client() -> None:
    """Finding 2: zero-size requests followed by one NUL byte are answered, and keep-alives keep the client."""
    connect_payload = bytearray(270)
    connect_payload[0:4] = b"Ping"
    connect_payload[265:269] = bytes((4, 1, 0, 0))
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, rate_hz=50.0,
                      client_timeout_s=1.0) as served:
        client = RawClient(served)
        try:
            client.send(_sdk_request(MessageId.CONNECT, bytes(connect_payload)))
            assert decode_server_info(client.receive(MessageId.SERVERINFO)).sender.natnet_version == (4, 1, 0, 0)
            client.send(_sdk_request(MessageId.REQUEST_MODELDEF))
            definitions = decode_model_definitions(client.receive(MessageId.MODELDEF), (4, 1, 0, 0))
            assert [b.name for b in definitions.rigid_bodies] == ["base", "person"]
            deadline = time.monotonic() + 3.0  # three client timeouts, kept alive every 0.2 s
            while time.monotonic() < deadline:
                client.send(_sdk_request(MessageId.KEEPALIVE))
                client.receive(MessageId.FRAMEOFDATA)
                time.sleep(0.2)
            assert list(served.clients) == [client.sock.getsockname()]
            assert served.rejected_packets == 0
        finally:
            client.close()


def test_version_negotiation_by_connect_and_bitstream(server: NatNetServer, raw: RawClient) -> None:
    """SERVERINFO names the server's own version; the CONNECT's bitstream is streamed when the server can; the
    Bitstream request changes it (never to one newer than the server) and, alone, answers the one in force."""
    me = raw.sock.getsockname()
    assert connect(raw, (3, 1, 0, 0)) == (4, 1, 0, 0) and server.clients[me] == (3, 1, 0, 0)
    decode_frame(raw.receive(MessageId.FRAMEOFDATA), (3, 1, 0, 0))
    assert connect(raw, (4, 2, 0, 0)) == (4, 1, 0, 0) and server.clients[me] == (4, 1, 0, 0)  # newer: the server's
    raw.send(encode_request("Bitstream,3.0"))
    assert decode_response(raw.receive(MessageId.RESPONSE)) == 0
    assert server.clients[me] == (3, 0, 0, 0)
    raw.send(encode_request("Bitstream"))
    assert decode_response(raw.receive(MessageId.RESPONSE)) == "Bitstream,3.0.0.0"
    for bad in ("Bitstream,9.9", "Bitstream,4.2", "Bitstream,x"):
        raw.send(encode_request(bad))
        assert decode_response(raw.receive(MessageId.RESPONSE)) == -1
    raw.send(encode_request("UpAxis"))
    assert decode_response(raw.receive(MessageId.RESPONSE)) == 1  # Y up (SampleClient3D.cpp:81-82)


def test_an_older_motive_cannot_stream_newer_bitstreams() -> None:
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, version="3.1", up_axis="z") as served:
        client = RawClient(served)
        try:
            assert connect(client, (4, 1, 0, 0)) == (3, 1, 0, 0)
            assert served.clients[client.sock.getsockname()] == (3, 1, 0, 0)
            client.send(encode_request("Bitstream,4.0"))
            assert decode_response(client.receive(MessageId.RESPONSE)) == -1
            client.send(encode_request("UpAxis"))
            assert decode_response(client.receive(MessageId.RESPONSE)) == 2
        finally:
            client.close()


def test_a_server_newer_than_the_codec_streams_only_what_a_client_asks_for() -> None:
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, version="4.2") as served:
        client = RawClient(served)
        try:
            assert connect(client) == (4, 2, 0, 0)
            client.send(encode_empty(MessageId.REQUEST_MODELDEF))
            client.send(encode_request("Bitstream,4.1"))
            assert decode_response(client.receive(MessageId.RESPONSE, limit=5)) == 0  # no frames, no MODELDEF before
            client.send(encode_empty(MessageId.REQUEST_MODELDEF))
            definitions = decode_model_definitions(client.receive(MessageId.MODELDEF), (4, 1, 0, 0))
            assert [b.name for b in definitions.rigid_bodies] == ["base", "person"]
        finally:
            client.close()


@pytest.mark.parametrize("version", [(3, 0, 0, 0), (3, 1, 0, 0), (4, 0, 0, 0), (4, 1, 0, 0)])
def test_modeldef_holds_cameras_from_4_0_and_the_force_plates_and_devices(version: tuple[int, int, int, int]) -> None:
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, cameras=3, force_plates=1,
                      devices=2) as served:
        client = RawClient(served)
        try:
            connect(client, version)
            client.send(encode_empty(MessageId.REQUEST_MODELDEF))
            definitions = decode_model_definitions(client.receive(MessageId.MODELDEF), version)
        finally:
            client.close()
    assert [b.name for b in definitions.rigid_bodies] == ["base", "person"]
    assert len(definitions.cameras) == (3 if version >= (4, 0, 0, 0) else 0)
    assert len(definitions.force_plates) == 1 and len(definitions.devices) == 2


def test_rename_and_add_flag_the_tracked_models_changed(server: NatNetServer, raw: RawClient) -> None:
    """Finding 5: a body renamed or added is described under its new name and frames carry params bit 1."""
    version = connect(raw)
    assert decode_frame(raw.receive(MessageId.FRAMEOFDATA), version).params & 0x02 == 0
    server.rename_body("person", "visitor")
    for _ in range(200):
        frame = decode_frame(raw.receive(MessageId.FRAMEOFDATA), version)
        if frame.params & 0x02:
            break
    assert frame.params & 0x02
    body_id = server.add_body("chair", (1.0, 2.0, 0.0))
    raw.send(encode_empty(MessageId.REQUEST_MODELDEF))
    definitions = decode_model_definitions(raw.receive(MessageId.MODELDEF), version)
    assert [(b.name, b.body_id) for b in definitions.rigid_bodies] == [("base", 1), ("visitor", 2), ("chair", 3)]
    assert body_id == 3
    frame = decode_frame(raw.receive(MessageId.FRAMEOFDATA), version)
    assert [b.body_id for b in frame.rigid_bodies] == [1, 2, 3]
    assert frame.rigid_bodies[2].position == pytest.approx((1.0, 0.0, -2.0))  # y-up
    with pytest.raises(ValueError, match="served: base, chair, visitor"):
        server.rename_body("ghost", "x")
    with pytest.raises(ValueError, match="already"):
        server.add_body("base", (0.0, 0.0, 0.0))


def test_the_4_1_precision_timestamp_is_the_capture_time(server: NatNetServer, raw: RawClient) -> None:
    version = connect(raw)
    before = time.time_ns()
    frame = decode_frame(raw.receive(MessageId.FRAMEOFDATA), version)
    stamp_s = frame.precision_timestamp_s + frame.precision_timestamp_fraction / 2**32
    assert abs(stamp_s - before / 1e9) < 5.0


def test_message_string_keepalive_unknown_and_garbage(server: NatNetServer, raw: RawClient) -> None:
    connect(raw)
    raw.send(encode_message_string("hello"))
    assert decode_string(raw.receive(MessageId.MESSAGESTRING)) == "hello"
    raw.send(b"\x07\x00\x99\x00garbage")
    raw.send(encode_empty(MessageId.KEEPALIVE))
    raw.send(encode_empty(55))
    raw.receive(MessageId.UNRECOGNIZED_REQUEST)
    assert server.rejected_packets == 1
    raw.send(encode_empty(MessageId.REQUEST_FRAMEOFDATA))
    raw.receive(MessageId.FRAMEOFDATA)
    raw.send(encode_empty(MessageId.DISCONNECT))
    deadline = time.monotonic() + 10.0
    while server.clients and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not server.clients


def test_tracking_loss_by_method_and_setting(server: NatNetServer, raw: RawClient) -> None:
    version = connect(raw)
    server.set_tracking_lost("person")
    for _ in range(200):
        frame = decode_frame(raw.receive(MessageId.FRAMEOFDATA), version)
        if not frame.rigid_bodies[1].tracked:
            break
    assert frame.rigid_bodies[0].tracked and frame.rigid_bodies[1].params == 0
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, lost=["base"]) as other:
        client = RawClient(other)
        try:
            connect(client)
            frame = decode_frame(client.receive(MessageId.FRAMEOFDATA), (4, 1, 0, 0))
            assert not frame.rigid_bodies[0].tracked and frame.rigid_bodies[1].tracked
        finally:
            client.close()


def test_dropout_is_seeded() -> None:
    """Each captured frame draws once from random.Random(seed): the frames missing are exactly those drawn < p."""
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, rate_hz=200.0, dropout=0.5,
                      seed=3) as lossy:
        client = RawClient(lossy)
        try:
            connect(client)
            numbers = [decode_frame(client.receive(MessageId.FRAMEOFDATA), (4, 1, 0, 0)).frame_number
                       for _ in range(30)]
        finally:
            client.close()
    draws = random.Random(3)
    expected_dropped = [n for n in range(numbers[-1] + 1) if draws.random() < 0.5]
    window = range(numbers[0], numbers[-1] + 1)
    assert [n for n in window if n not in numbers] == [n for n in expected_dropped if n in window]
    assert lossy.frames_dropped > 0


@pytest.mark.parametrize("version", ["3.0", "3.1", "4.0", "4.1"])
def test_the_natnet_package_client_connects_reads_modeldef_and_frames_and_is_kept(version: str) -> None:
    """The ``natnet`` 0.3.0 package (TimSchneider42/python-natnet-client, a port of the SDK's Python sample) against
    the emulator as a Motive streaming ``version``, unicast: CONNECT ("Ping"), SERVERINFO, MODELDEF (with the
    cameras from 4.0), frames, and its keep-alives keep it served past three client timeouts (2.25 s)."""
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, rate_hz=100.0, version=version,
                      client_timeout_s=0.75) as served:
        client = NatNetClient("127.0.0.1", "127.0.0.1", command_port=served.command_port, use_multicast=False)
        frames: list = []
        definitions: list = []
        client.on_data_frame_received_event.handlers.append(frames.append)
        client.on_data_description_received_event.handlers.append(definitions.append)
        client.connect(timeout=10.0)
        try:
            assert client.protocol_version == TheirVersion(*(int(v) for v in version.split(".")))
            assert client.server_info.application_name == "Motive"
            client.request_modeldef()
            client.run_async()
            deadline = time.monotonic() + 10.0
            while not (frames and definitions) and time.monotonic() < deadline:
                time.sleep(0.02)
            assert frames and definitions
            time.sleep(3 * served.client_timeout_s)
            count = len(frames)
            deadline = time.monotonic() + 10.0
            while len(frames) < count + 10 and time.monotonic() < deadline:
                time.sleep(0.02)
            assert len(frames) >= count + 10  # still streamed to
            assert len(served.clients) == 1 and served.requests[MessageId.KEEPALIVE] > 0
        finally:
            client.shutdown()
    numbers = [f.prefix.frame_number for f in frames]
    assert numbers == sorted(numbers) and len(set(numbers)) == len(numbers)
    names = {d.id_num: d.name for d in definitions[0].rigid_bodies}
    assert names == {1: "base", 2: "person"}
    assert len(definitions[0].cameras) == (4 if version >= "4.0" else 0)
    for body in frames[-1].rigid_bodies:
        sample = SCENE[body.id_num - 1]
        position, quaternion = _world(body.pos, body.rot)
        assert body.tracking_valid
        assert position == pytest.approx(sample.position, abs=1e-6)
        assert quaternion == pytest.approx(sample.quaternion, abs=1e-6)


MOTIONCAPTURE = """
import sys, motioncapture
mc = motioncapture.connect("optitrack", {"hostname": "127.0.0.1", "interface_ip": "127.0.0.1",
                                         "port_command": sys.argv[1]})
print("connected", len(mc.rigidBodies), flush=True)
"""


@pytest.mark.parametrize("version", ["3.0", "3.1", "4.0", "4.1"])
def test_motioncapture_connects_and_reads_the_modeldef(version: str) -> None:
    """libmotioncapture 1.1's own NatNet decoder (C++, in a subprocess): a bare CONNECT header, SERVERINFO, a bare
    REQUEST_MODELDEF and its MODELDEF parse (with the emulator's cameras from 4.0). Its unicast mode then binds the
    announced data port and waits there for frames, sending no keep-alive; a Motive (and this emulator) sends
    unicast frames to the address the client CONNECTed from (SDK PacketClient.cpp:478-480), so its frames are not
    tested."""
    pytest.importorskip("motioncapture")
    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0, version=version) as served:
        result = subprocess.run([sys.executable, "-c", MOTIONCAPTURE, str(served.command_port)], capture_output=True,
                                text=True, timeout=60)
        requests = dict(served.requests)
    assert result.returncode == 0, result.stderr
    assert "connected 0" in result.stdout
    assert requests[MessageId.CONNECT] == 1 and requests[MessageId.REQUEST_MODELDEF] == 1
    assert served.rejected_packets == 0


def test_trajectory_source_csv_and_yaml(tmp_path: Path) -> None:
    csv_file = tmp_path / "walk.csv"
    csv_file.write_text("t,name,x,y,z,qx,qy,qz,qw\n0,person,0,0,1.7,0,0,0,1\n1,person,1,0,1.7,0,0,0,1\n"
                        "0,base,5,5,0,0,0,0,1\n")
    source = TrajectoryBodySource(csv_file)
    assert source.bodies() == [("person", 1), ("base", 2)]
    assert source.pose("person", 0.5)[0] == pytest.approx((0.5, 0.0, 1.7))
    assert source.pose("person", 9.0)[0] == (1.0, 0.0, 1.7)
    yaml_file = tmp_path / "walk.yaml"
    yaml_file.write_text("- {t: 0, name: base, x: 1, y: 2, z: 0, qx: 0, qy: 0, qz: 0, qw: 1}\n")
    with NatNetServer(TrajectoryBodySource(yaml_file), command_port=0, data_port=0) as served:
        client = RawClient(served)
        try:
            version = connect(client)
            frame = decode_frame(client.receive(MessageId.FRAMEOFDATA), version)
        finally:
            client.close()
    assert _world(frame.rigid_bodies[0].position, (0, 0, 0, 1))[0] == pytest.approx((1, 2, 0))


@pytest.mark.parametrize(("name", "text", "where"), [
    ("a.csv", "t,name,x\n", "a.csv:1"),
    ("b.csv", "t,name,x,y,z,qx,qy,qz,qw\n0,p,0,0,0,0,0,0,1\n1,p,0,0\n", "b.csv:3"),
    ("c.csv", "t,name,x,y,z,qx,qy,qz,qw\n0,p,0,0,0,0,0,0,2\n", "c.csv:2"),
    ("d.csv", "t,name,x,y,z,qx,qy,qz,qw\n0,p,zero,0,0,0,0,0,1\n", "d.csv:2"),
    ("e.yaml", "- {t: 0, name: p, x: 0, y: 0, z: 0, qx: 0, qy: 0, qz: 0, qw: 1}\n- {t: 1, name: p}\n", "e.yaml:2"),
    ("f.yaml", "- [unclosed\n", "f.yaml"),
])
def test_broken_trajectory_files_name_file_and_line(tmp_path: Path, name: str, text: str, where: str) -> None:
    (tmp_path / name).write_text(text)
    with pytest.raises(TrajectoryFileError, match=where.replace(".", r"\.")):
        TrajectoryBodySource(tmp_path / name)


def test_node_settings() -> None:
    from emulators.mocap.node import MocapEmulatorConfig

    config = MocapEmulatorConfig(name="mocap_emulator")
    assert (config.protocols, config.natnet_command_port, config.rate_hz, config.up_axis) == (("natnet",), 1510,
                                                                                               120.0, "y")
    for bad in ({"protocols": ()}, {"protocols": ("vicon",)}, {"protocols": ("natnet", "natnet")},
                {"natnet_version": "2.9"}, {"up_axis": "x"}, {"dropout": 1.0}, {"natnet_command_port": 70000},
                {"latency_s": -0.1}, {"base_body": ""}):
        with pytest.raises(ConfigError):
            MocapEmulatorConfig(name="mocap_emulator", **bad)


def test_node_controls_rename_and_add_through_the_inject_path() -> None:
    """``htmpc-stack inject mocap_emulator 'rename person visitor'`` / ``'add chair 1 2 0'`` reach the server."""
    import types

    from emulators.mocap.node import MocapEmulatorConfig, MocapEmulatorNode

    with NatNetServer(StaticBodySource(SCENE), command_port=0, data_port=0) as served:
        node = types.SimpleNamespace(config=MocapEmulatorConfig(name="mocap_emulator"), natnet=served,
                                     servers=[served])
        apply = MocapEmulatorNode.apply_control
        assert apply(node, "rename person visitor") == "ok: rename person visitor"  # type: ignore[arg-type]
        assert apply(node, "add chair 1 2 0") == "ok: add chair (id 3)"  # type: ignore[arg-type]
        assert apply(node, "add chair 1 2 0").startswith("error: a rigid body is already")  # type: ignore[arg-type]
        assert apply(node, "add stool 1 nan 0").startswith("error: position")  # type: ignore[arg-type]
        assert apply(node, "rename ghost x").startswith("error: no rigid body 'ghost'")  # type: ignore[arg-type]
        assert apply(node, "lose visitor") == "ok: lose visitor"  # type: ignore[arg-type]
        assert "rename OLD NEW" in apply(node, "teleport base")  # type: ignore[arg-type]
        client = RawClient(served)
        try:
            version = connect(client)
            client.send(encode_empty(MessageId.REQUEST_MODELDEF))
            names = [b.name for b in decode_model_definitions(client.receive(MessageId.MODELDEF), version).rigid_bodies]
            frame = decode_frame(client.receive(MessageId.FRAMEOFDATA), version)
        finally:
            client.close()
    assert names == ["base", "visitor", "chair"] and not frame.rigid_bodies[1].tracked
