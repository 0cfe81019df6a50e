"""The bridge's ``vrpn`` backend against the VRPN server emulator, in-process: poses, loss, the server going away."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import pytest

from emulators.mocap.source import RigidBodySample, StaticBodySource
from emulators.mocap.vrpn_server import VrpnServer
from htmpc_stack.runtime.clock_mapping import ClockMapping
from mocap_bridge.backend import MOCAP_BACKENDS
from mocap_bridge.backend_settings import VrpnSettings
from mocap_bridge.config import MocapConfig
from mocap_bridge.frame import MocapFrame
from mocap_bridge.vrpn_backend import VrpnMocapBackend, planar
from protocols.vrpn import TrackerPose
from stackbase.errors import ConfigError

TIMEOUT_S = 30.0
YAW = 0.75
BODIES = [RigidBodySample("base", 1, (1.25, -0.5, 0.1), (0.0, 0.0, math.sin(YAW / 2), math.cos(YAW / 2))),
          RigidBodySample("person", 2, (3.0, 2.0, 1.7), (0.0, 0.0, 0.0, 1.0)),
          RigidBodySample("box", 3, (0.5, 0.5, 0.0), (0.0, 0.0, 0.0, 1.0))]


class StubNode:
    """What the backend uses of its node: the log and the stack clock."""

    log = logging.getLogger("test.vrpn")

    @staticmethod
    def now_ns() -> int:
        return time.time_ns()


def backend(port: int, **settings: object) -> VrpnMocapBackend:
    config = MocapConfig(name="mocap", backend="vrpn",
                         backend_settings={"port": port, "stale_after_s": 0.3, **settings})
    return VrpnMocapBackend(StubNode(), config)  # type: ignore[arg-type]


def wait_frame(source: VrpnMocapBackend, accept: Callable[[MocapFrame], bool]) -> MocapFrame:
    deadline = time.monotonic() + TIMEOUT_S
    while time.monotonic() < deadline:
        frame = source.read()
        if frame is not None and accept(frame):
            return frame
        time.sleep(0.01)
    raise AssertionError("no such frame")


def test_registered_and_configured() -> None:
    assert MOCAP_BACKENDS.load("vrpn") is VrpnMocapBackend
    config = VrpnSettings.of(MocapConfig(name="mocap", backend="vrpn"))
    assert (config.host, config.port) == ("127.0.0.1", 3883)
    for bad in ({"port": 0}, {"port": 70000}, {"host": ""}, {"host": 5}):
        with pytest.raises(ConfigError, match=rf"^vrpn\.{next(iter(bad))}"):
            MocapConfig(name="mocap", backend="vrpn", backend_settings=bad)


def test_up_axis_y_for_motive_s_vrpn_output_and_z_by_default() -> None:
    """Finding 7: ``up_axis: y`` reads a y-up VRPN server (Motive's VRPN output in its default setting) into the
    z-up world; the vrpn backend's default stays ``z`` (Vicon's convention)."""
    tilted = (0.1, -0.2, 0.3, math.sqrt(1 - 0.14))
    bodies = [BODIES[0], RigidBodySample("tilted", 4, (0.5, -1.5, 2.0), tilted)]
    assert VrpnSettings.of(MocapConfig(name="mocap", backend="vrpn")).up_axis == "z"
    with VrpnServer(StaticBodySource(bodies), port=0, up_axis="y") as server:
        source = backend(server.port, up_axis="y")
        try:
            frame = wait_frame(source, lambda f: f.base is not None and "tilted" in f.bodies)
        finally:
            source.close()
    assert frame.base == pytest.approx((1.25, -0.5, YAW), abs=1e-6)
    assert frame.bodies["tilted"].position == pytest.approx((0.5, -1.5, 2.0), abs=1e-6)
    assert frame.bodies["tilted"].quaternion == pytest.approx(tilted, abs=1e-6)


def test_base_pose_and_named_bodies_on_the_stack_clock() -> None:
    with VrpnServer(StaticBodySource(BODIES), port=0, clock_offset_s=-3600.0) as server:
        source = backend(server.port, bodies=("person",))
        try:
            frame = wait_frame(source, lambda f: f.base is not None and "person" in f.bodies)
        finally:
            source.close()
    assert frame.base == pytest.approx((1.25, -0.5, YAW), abs=1e-9)
    assert set(frame.bodies) == {"person"}  # only the configured bodies, not the box
    assert frame.bodies["person"].position == pytest.approx((3.0, 2.0, 1.7), abs=1e-12)
    assert frame.lost == ()
    assert abs(frame.stamp_ns - time.time_ns()) < 60e9  # the server's hour behind is mapped away


def test_every_streamed_body_when_none_are_named() -> None:
    with VrpnServer(StaticBodySource(BODIES), port=0) as server:
        source = backend(server.port)
        try:
            frame = wait_frame(source, lambda f: set(f.bodies) == {"person", "box"})
        finally:
            source.close()
    assert frame.base is not None


def test_a_lost_base_is_withheld_and_named_and_comes_back() -> None:
    with VrpnServer(StaticBodySource(BODIES), port=0) as server:
        source = backend(server.port, bodies=("person", "ghost"))
        try:
            first = wait_frame(source, lambda f: f.base is not None)
            assert first.lost == ("ghost",)  # never reported
            server.lose("base")
            lost = wait_frame(source, lambda f: f.base is None)
            assert set(lost.lost) == {"base", "ghost"} and "person" in lost.bodies
            server.regain("base")
            back = wait_frame(source, lambda f: f.base is not None)
            assert back.lost == ("ghost",)
            assert back.stamp_ns > lost.stamp_ns > first.stamp_ns
        finally:
            source.close()


def test_the_server_closing_and_coming_back() -> None:
    server = VrpnServer(StaticBodySource(BODIES), port=0).start()
    port = server.port
    source = backend(port)
    try:
        wait_frame(source, lambda f: f.base is not None)
        assert source.connections == 1
        server.close()
        deadline = time.monotonic() + TIMEOUT_S
        while source.connected.is_set() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert not source.connected.is_set()
        time.sleep(0.4)  # longer than stale_after_s: what was read before is stale now
        source.read()
        assert source.read() is None  # nothing new while the server is away
        server = VrpnServer(StaticBodySource(BODIES), port=port).start()
        wait_frame(source, lambda f: f.base is not None)
        assert source.connections == 2
    finally:
        source.close()
        server.close()


def test_planar_yaw_of_a_z_up_quaternion() -> None:
    for yaw in (-3.0, -0.5, 0.0, 1.0, 3.1):
        pose = TrackerPose(0, (1.0, 2.0, 3.0), (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))
        assert planar(pose) == pytest.approx((1.0, 2.0, yaw))


def test_the_server_clock_offset_is_the_least_delay_over_the_window_and_stamps_never_go_back() -> None:
    clock = ClockMapping(window=3, strictly_increasing=False)
    assert clock.offset_ns is None
    assert clock.stamp(1000, 1500) == 1500  # delay 500
    assert clock.stamp(2000, 2200) == 2200  # delay 200: the least so far
    assert clock.stamp(3000, 3900) == 3200  # delayed more: stamped with the least delay
    assert clock.offset_ns == 200
    clock.stamp(4000, 4900)
    clock.stamp(5000, 5900)  # the 200 has left the window
    assert clock.offset_ns == 900
    clock.reset()
    assert clock.offset_ns is None
