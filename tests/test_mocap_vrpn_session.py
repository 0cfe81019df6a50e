"""The ``vrpn`` backend's decisions (mocap_bridge.vrpn_session) on a fake clock: a connection's bytes in with their
arrival, frames out; no socket, no thread."""

from __future__ import annotations

import math

import pytest

from mocap_bridge.backend_settings import VrpnSettings
from mocap_bridge.vrpn_session import VrpnSession
from protocols.vrpn import (
    POS_QUAT,
    SENDER_DESCRIPTION,
    TYPE_DESCRIPTION,
    TrackerPose,
    VrpnMessage,
    VrpnProtocolError,
    encode_cookie,
    encode_description,
    encode_message,
    encode_pos_quat,
    stamp,
)

MS = 1_000_000
YAW = 0.7
Q_YAW = (0.0, 0.0, math.sin(YAW / 2), math.cos(YAW / 2))
TYPE_ID = 2


def session(**settings: object) -> VrpnSession:
    s = VrpnSession(VrpnSettings(**settings))  # type: ignore[arg-type]
    assert s.start() == encode_cookie()
    return s


def names(*trackers: str) -> bytes:
    out = encode_cookie() + encode_message(encode_description(TYPE_DESCRIPTION, TYPE_ID, POS_QUAT))
    for sender, name in enumerate(trackers):
        out += encode_message(encode_description(SENDER_DESCRIPTION, sender, name))
    return out


def report(sender: int, server_ns: int, position: tuple[float, float, float], sensor: int = 0) -> bytes:
    body = encode_pos_quat(TrackerPose(sensor, position, Q_YAW))
    return encode_message(VrpnMessage(sender, TYPE_ID, *stamp(server_ns), body))


def test_a_connection_counts_at_the_cookie_and_reports_become_one_frame() -> None:
    s = session()
    s.feed(names("base", "cart"), 0)
    assert s.connections == 1 and s.cookie is not None
    assert s.take_frame(0) is None  # nothing reported yet
    s.feed(report(0, 1000 * MS, (1.0, 2.0, 0.0)) + report(1, 1000 * MS, (3.0, 0.0, 0.5)), 10 * MS)
    got = s.take_frame(10 * MS)
    assert got is not None and got.stamp_ns == 10 * MS and got.lost == ()
    assert got.base is not None and got.base[:2] == (1.0, 2.0) and got.base[2] == pytest.approx(YAW)
    assert set(got.bodies) == {"cart"}
    assert s.take_frame(11 * MS) is None  # nothing new


def test_a_tracker_not_reported_for_stale_after_s_is_lost_and_other_sensors_ignored() -> None:
    s = session(bodies=("cart",))
    s.feed(names("base", "cart", "wand"), 0)
    s.feed(report(0, 1000 * MS, (1.0, 2.0, 0.0)) + report(1, 1000 * MS, (3.0, 0.0, 0.5)), 10 * MS)
    assert s.take_frame(10 * MS) is not None
    s.feed(report(1, 1200 * MS, (3.1, 0.0, 0.5)) + report(2, 1200 * MS, (0.0, 0.0, 0.0))
           + report(0, 1200 * MS, (9.0, 9.0, 0.0), sensor=1), 210 * MS)
    got = s.take_frame(210 * MS)
    assert got is not None and got.base is None and got.lost == ("base",) and set(got.bodies) == {"cart"}


def test_a_new_connection_starts_the_names_and_counts_again() -> None:
    s = session()
    s.feed(names("base"), 0)
    s.start()
    with pytest.raises(VrpnProtocolError):  # a report before the server's cookie: not a VRPN stream
        s.feed(report(0, 1000 * MS, (1.0, 2.0, 0.0)), 10 * MS)
    s.start()
    s.feed(names("other", "base") + report(1, 1000 * MS, (1.0, 2.0, 0.0)), 10 * MS)  # ids by this server's names
    got = s.take_frame(10 * MS)
    assert s.connections == 2 and got is not None and got.base is not None and got.base[:2] == (1.0, 2.0)


def test_garbage_is_refused() -> None:
    s = session()
    with pytest.raises(VrpnProtocolError):
        s.feed(b"not a vrpn cookie at all", 0)
    assert s.connections == 0
