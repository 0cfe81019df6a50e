"""The ``natnet`` backend's decisions (mocap_bridge.natnet_session) on a fake clock: datagrams in with their time,
packets out; no socket, no thread."""

from __future__ import annotations

import logging

from mocap_bridge.backend_settings import NatNetSettings
from mocap_bridge.natnet_session import (
    KEEPALIVE_PERIOD_S,
    NEGOTIATION_RETRY_S,
    RECONNECT_AFTER_S,
    REQUEST_TIMEOUT_S,
    REQUEST_TRIES,
    NatNetSession,
)
from protocols.natnet.packets import (
    FrameOfData,
    MessageId,
    NatNetSender,
    RigidBodyData,
    RigidBodyDescription,
    ServerInfo,
    decode_connect,
    decode_packet,
    decode_string,
    encode_frame,
    encode_model_definitions,
    encode_response,
    encode_server_info,
)

LOG = logging.getLogger("test_mocap_natnet_session")
V41 = (4, 1, 0, 0)


def session(**settings: object) -> NatNetSession:
    return NatNetSession(NatNetSettings(up_axis="z", **settings), LOG)  # type: ignore[arg-type]


def ids(packets: list[bytes]) -> list[int]:
    return [decode_packet(p)[0] for p in packets]


def server_info(version: tuple[int, int, int, int] = V41) -> bytes:
    return encode_server_info(ServerInfo(NatNetSender("Motive", (3, 1, 0, 0), version), clock_frequency_hz=1000))


def streaming(s: NatNetSession, t: float = 0.0, *, connecting: bool = True) -> None:
    if connecting:
        assert ids(s.tick(t)) == [MessageId.CONNECT]
    assert ids(s.datagram(server_info(), t, 0)) == [MessageId.REQUEST_MODELDEF]
    definitions = [RigidBodyDescription("base", 3), RigidBodyDescription("cart", 9)]
    assert s.datagram(encode_model_definitions(definitions, V41), t, 0) == []


def frame(number: int, *bodies: RigidBodyData) -> bytes:
    return encode_frame(FrameOfData(number, bodies, camera_mid_exposure_ticks=1000, transmit_ticks=1002), V41)


def test_connect_settle_and_a_frame_stamped_at_its_arrival_minus_the_reported_latency() -> None:
    s = session()
    connect = s.tick(0.0)
    _, payload = decode_packet(connect[0])
    assert decode_connect(payload).bitstream_version == V41
    streaming(s, connecting=False)
    assert s.version == V41 and s.names == {3: "base", 9: "cart"}
    s.datagram(frame(1, RigidBodyData(3, (1.0, 2.0, 0.3), (0.0, 0.0, 0.0, 1.0)),
                     RigidBodyData(9, (0.0, 0.5, 0.4), (0.0, 0.0, 0.0, 1.0))), 0.01, 5_000_000_000)
    got = s.take_frame(0.01, 5_000_000_000)
    assert got is not None and got.base == (1.0, 2.0, 0.0) and set(got.bodies) == {"cart"} and got.lost == ()
    assert got.stamp_ns == 5_000_000_000 - 2_000_000  # 2 ticks of a 1 kHz clock
    assert s.take_frame(0.02, 0) is None
    assert ids(s.tick(0.5)) == [MessageId.KEEPALIVE]  # at once when streaming, then each second
    assert ids(s.tick(1.0)) == []
    assert ids(s.tick(0.5 + KEEPALIVE_PERIOD_S)) == [MessageId.KEEPALIVE]


def test_silence_loses_every_body_once_then_connects_again() -> None:
    s = session()
    streaming(s)
    s.datagram(frame(1, RigidBodyData(3, (1.0, 2.0, 0.3), (0.0, 0.0, 0.0, 1.0))), 0.0, 1)
    assert s.take_frame(0.0, 1) is not None
    stale = s.take_frame(0.2, 2)  # stale_after_s 0.1
    assert stale is not None and stale.base is None and stale.lost == ("base",)
    assert s.take_frame(0.3, 3) is None
    assert MessageId.CONNECT in ids(s.tick(RECONNECT_AFTER_S + 0.01)) and s.version is None


def test_an_unknown_body_id_asks_for_the_model_definitions_again() -> None:
    s = session()
    streaming(s)
    assert ids(s.datagram(frame(1, RigidBodyData(4, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))), 1.0, 1)) \
        == [MessageId.REQUEST_MODELDEF]
    got = s.take_frame(1.0, 1)
    assert got is not None and got.base is None and got.lost == ("base",)


def test_an_older_server_is_asked_for_its_bitstreams_then_given_up_on() -> None:
    s = session()
    s.tick(0.0)
    asked = s.datagram(server_info((2, 9, 0, 0)), 0.0, 0)  # NatNet 2.9: no bitstream this bridge decodes
    assert asked == [] and s.version is None  # no candidate not newer than 2.9: connect again later
    assert s.tick(1.5) == []
    assert ids(s.tick(NEGOTIATION_RETRY_S + 0.01)) == [MessageId.CONNECT]


def test_a_bitstream_request_is_sent_again_then_the_next_one_asked() -> None:
    s = session()
    s.tick(0.0)
    first = s.datagram(server_info((4, 2, 0, 0)), 0.0, 0)  # a newer server: 4.1 asked for
    assert [decode_string(decode_packet(p)[1]) for p in first] == ["Bitstream,4.1"]
    t = 0.0
    for _ in range(REQUEST_TRIES - 1):
        t += REQUEST_TIMEOUT_S
        assert [decode_string(decode_packet(p)[1]) for p in s.tick(t)] == ["Bitstream,4.1"]
    t += REQUEST_TIMEOUT_S
    assert [decode_string(decode_packet(p)[1]) for p in s.tick(t)] == ["Bitstream,4.0"]
    assert ids(s.datagram(encode_response(0), t, 0)) == [MessageId.REQUEST_MODELDEF] and s.version == (4, 0, 0, 0)


def test_a_packet_that_does_not_decode_is_counted() -> None:
    s = session()
    assert s.datagram(b"\x07", 0.0, 0) == []
    assert s.rejected_packets == 1
