"""The VRPN server emulator against an independent client (libmotioncapture's VRPN backend, in a subprocess)
and against a raw client on the codec: poses, tracking loss, dropout."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

import pytest

from emulators.mocap.source import RigidBodySample, StaticBodySource
from emulators.mocap.vrpn_server import VrpnServer
from protocols.vrpn import POS_QUAT, NameTable, VrpnDecoder, decode_pos_quat, encode_cookie

pytest.importorskip("motioncapture")

BODIES = [RigidBodySample("base", 1, (1.25, -0.5, 0.1), (0.0, 0.0, 0.3826834323650898, 0.9238795325112867)),
          RigidBodySample("person", 2, (3.0, 2.0, 1.7), (0.1, -0.2, 0.3, 0.9273618495495703))]
TIMEOUT_S = 60.0

PROBE = """
import json, sys, motioncapture
mc = motioncapture.connect("vrpn", {"hostname": sys.argv[1]})
seen, frames = {}, 0
while frames < int(sys.argv[2]):
    mc.waitForNextFrame()
    bodies = mc.rigidBodies
    if bodies:
        frames += 1
    for name, body in bodies.items():
        q = body.rotation
        seen[name] = [[float(v) for v in body.position], [q.x, q.y, q.z, q.w]]
print(json.dumps(seen), flush=True)
"""


def probe(hostname: str, frames: int) -> dict[str, list[list[float]]]:
    """What motioncapture reads over ``frames`` frames that hold a body (each body's newest pose)."""
    done = subprocess.run([sys.executable, "-c", PROBE, hostname, str(frames)], capture_output=True, text=True,
                          timeout=TIMEOUT_S, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("scheme", ["", "tcp://"])
def test_motioncapture_reads_every_pose_to_a_micrometre(scheme: str) -> None:
    """Classic names (UDP lob, the server calls back) and tcp:// names (direct) both connect."""
    with VrpnServer(StaticBodySource(BODIES), port=0) as server:
        seen = probe(f"{scheme}127.0.0.1:{server.port}", 30)
    assert set(seen) == {"base", "person"}
    for body in BODIES:
        position, quaternion = seen[body.name]
        assert position == pytest.approx(body.position, abs=1e-6)
        assert quaternion == pytest.approx(body.quaternion, abs=1e-6)


def test_a_lost_body_is_not_reported_until_regained() -> None:
    with VrpnServer(StaticBodySource(BODIES), port=0) as server:
        server.lose("base")
        assert set(probe(f"127.0.0.1:{server.port}", 30)) == {"person"}
        server.regain("base")
        assert set(probe(f"127.0.0.1:{server.port}", 30)) == {"base", "person"}


def test_an_untracked_sample_is_not_reported() -> None:
    hidden = RigidBodySample("person", 2, (3.0, 2.0, 1.7), (0, 0, 0, 1), tracked=False)
    with VrpnServer(StaticBodySource([BODIES[0], hidden]), port=0) as server:
        assert set(probe(f"tcp://127.0.0.1:{server.port}", 20)) == {"base"}


def reports(port: int, count: int, *, timeout_s: float = TIMEOUT_S) -> dict[str, int]:
    """Pos_Quat reports per tracker over the first ``count`` reports a raw client receives (or ``timeout_s``)."""
    counts: dict[str, int] = {}
    deadline = time.monotonic() + timeout_s
    with socket.create_connection(("127.0.0.1", port), timeout=1.0) as sock:
        sock.sendall(encode_cookie())
        decoder, names = VrpnDecoder(), NameTable()
        while sum(counts.values()) < count and time.monotonic() < deadline:
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            assert data, "the server closed the connection"
            for message in decoder.feed(data):
                if not names.learn(message) and names.types.get(message.type) == POS_QUAT:
                    assert decode_pos_quat(message.payload).sensor == 0
                    name = names.senders[message.sender]
                    counts[name] = counts.get(name, 0) + 1
    return counts


def test_dropout_drops_reports_independently() -> None:
    with VrpnServer(StaticBodySource(BODIES), port=0, dropout=0.5, seed=3) as server:
        counts = reports(server.port, 200)
        assert server.reports_dropped > 0
        assert set(counts) == {"base", "person"}
        assert server.frames_sent > 0
    with VrpnServer(StaticBodySource(BODIES), port=0, dropout=1.0) as server:
        assert reports(server.port, 1, timeout_s=1.0) == {}
        assert server.reports_dropped > 0


def test_a_client_speaking_garbage_is_dropped_and_the_server_serves_on() -> None:
    with VrpnServer(StaticBodySource(BODIES), port=0) as server:
        with socket.create_connection(("127.0.0.1", server.port), timeout=TIMEOUT_S) as sock:
            sock.sendall(b"GET / HTTP/1.1\r\n\r\n" + b"\0" * 24)
            data = b""
            while chunk := sock.recv(65536):  # the cookie, then the end of the connection
                data += chunk
            assert data.startswith(b"vrpn: ver. 07.38  0")
        assert set(reports(server.port, 10)) == {"base", "person"}


def test_server_settings_are_validated() -> None:
    from stackbase.errors import ConfigError

    for kwargs in ({"rate_hz": 0.0}, {"latency_s": -1.0}, {"dropout": 1.5}):
        with pytest.raises(ConfigError):
            VrpnServer(StaticBodySource(BODIES), port=0, **kwargs)  # type: ignore[arg-type]
