"""The motion-capture bridge's library without Zenoh: delay line, pose noise, configuration."""

import math
from pathlib import Path

import numpy as np
import pytest

from htmpc_stack.messages import PlantBaseState, TrackedBody
from htmpc_stack.profile import ProfileError, load_profile, node_config
from mocap_bridge.backend_settings import NatNetSettings, SimSettings, VrpnSettings
from mocap_bridge.capture import SimCapture
from mocap_bridge.config import MocapConfig
from mocap_bridge.delay_line import DelayLine
from mocap_bridge.errors import MocapError
from mocap_bridge.frame import BodyPose, MocapFrame
from mocap_bridge.logic import SILENT_S, MocapLogic
from mocap_bridge.pose_noise import PoseNoise
from stackbase.errors import ConfigError, StackError

MS = 1_000_000
FRAME = MocapFrame(
    stamp_ns=7,
    base=(1.0, -2.0, 3.1),
    bodies={
        "person_1": BodyPose(position=(2.0, 0.5, 0.0), quaternion=(0.0, 0.0, math.sin(0.4), math.cos(0.4))),
        "cup": BodyPose(position=(0.0, 1.0, 0.8), quaternion=(0.0, 0.0, 0.0, 1.0)),
    },
)


def test_zero_latency_passes_each_item_at_once() -> None:
    line: DelayLine[int] = DelayLine(0)
    for stamp in (0, 10, 20):
        line.push(stamp * MS, stamp)
        assert line.pop(stamp * MS) == stamp
    assert len(line) == 0 and line.pop(30 * MS) is None


def test_latency_holds_items_until_the_clock_passes_stamp_plus_latency() -> None:
    line: DelayLine[int] = DelayLine(50 * MS)
    released = {}
    for now in range(0, 200, 10):
        line.push(now * MS, now)
        item = line.pop(now * MS)
        if item is not None:
            released[now] = item
    assert released == {now: now - 50 for now in range(50, 200, 10)}


def test_jittery_sampling_loses_no_item_and_adds_at_most_one_period() -> None:
    # The plant's clock sampled every 10 ms on its 4 ms grid: stamps 8 and 12 ms apart, which makes two
    # items due at once every other call. Each still comes out, at most one call late.
    line: DelayLine[int] = DelayLine(50 * MS)
    stamp, released = 0, []
    for k in range(1000):
        stamp += (8, 12)[k % 2] * MS
        line.push(stamp, stamp)
        item = line.pop(stamp)
        if item is not None:
            released.append((stamp - item) // MS - 50)
    assert len(released) >= 1000 - 6  # all but the first 50 ms
    assert 0 <= min(released) and max(released) <= 12


def test_after_a_stall_old_items_are_dropped_so_delay_does_not_build_up() -> None:
    line: DelayLine[int] = DelayLine(20 * MS)
    for stamp in range(0, 100, 10):
        line.push(stamp * MS, stamp)
    assert line.pop(100 * MS) == 70  # 0..60 dropped; 80 is the next one due
    assert line.pop(100 * MS) == 80
    assert line.pop(100 * MS) is None and len(line) == 1


def test_pop_newest_takes_what_is_due_at_one_instant_and_drops_the_older() -> None:
    line: DelayLine[int] = DelayLine(20 * MS)
    for stamp in (0, 10, 20, 30, 100):  # a long step after 30 ms
        line.push(stamp * MS, stamp)
    assert line.pop_newest(15 * MS) is None
    assert line.pop_newest(100 * MS) == 30  # 0..30 due: the newest; 100 is due at 120
    assert line.pop_newest(110 * MS) is None and len(line) == 1
    assert line.pop_newest(120 * MS) == 100 and len(line) == 0


def test_delay_line_rejects_negative_latency_and_out_of_order_stamps() -> None:
    with pytest.raises(MocapError, match="latency"):
        DelayLine(-1)
    line: DelayLine[int] = DelayLine(0)
    line.push(10, 1)
    with pytest.raises(MocapError, match="older than the newest"):
        line.push(5, 2)


def test_zero_noise_returns_the_truth_exactly() -> None:
    assert PoseNoise(0.0, 0.0, seed=3).apply(FRAME) == FRAME


def test_noise_is_seeded_unbiased_with_the_configured_spread() -> None:
    frames = [PoseNoise(0.01, 0.02, seed=5).apply(FRAME) for _ in range(2)]
    assert frames[0] == frames[1]  # the same seed repeats the run
    noise = PoseNoise(0.01, 0.02, seed=5)
    samples = [noise.apply(FRAME) for _ in range(4000)]
    x = np.array([frame.base[0] for frame in samples])
    yaw_error = np.array([math.remainder(frame.base[2] - FRAME.base[2], 2 * math.pi) for frame in samples])
    cup_z = np.array([frame.bodies["cup"].position[2] for frame in samples])
    assert abs(x.mean() - 1.0) < 1e-3 and x.std() == pytest.approx(0.01, rel=0.05)
    assert abs(yaw_error.mean()) < 2e-3 and yaw_error.std() == pytest.approx(0.02, rel=0.05)
    assert cup_z.std() == pytest.approx(0.01, rel=0.05)
    # Yaw 3.1 rad plus noise crosses pi: published wrapped.
    assert all(-math.pi <= frame.base[2] <= math.pi for frame in samples) and yaw_error.max() > 0.05
    for frame in samples[:50]:  # every noisy pose is a valid TrackedBody: unit quaternion
        body = frame.bodies["person_1"]
        TrackedBody(stamp_ns=0, seq=0, name="person_1", position=body.position, quaternion=body.quaternion)
        assert math.hypot(*body.quaternion) == pytest.approx(1.0, abs=1e-12)


def test_each_pose_draws_from_its_own_stream_so_other_bodies_do_not_change_its_noise() -> None:
    base_only = MocapFrame(stamp_ns=7, base=FRAME.base, bodies={})
    cup_only = MocapFrame(stamp_ns=7, base=FRAME.base, bodies={"cup": FRAME.bodies["cup"]})
    alone, with_bodies, with_cup = (PoseNoise(0.01, 0.02, seed=5) for _ in range(3))
    for _ in range(3):  # in simulation, bodies arrive on their own schedule: frames differ in what they hold
        base = alone.apply(base_only)
        full = with_bodies.apply(FRAME)
        cup = with_cup.apply(cup_only)
        assert base.base == full.base == cup.base
        assert full.bodies["cup"] == cup.bodies["cup"]
    assert full.bodies["cup"] != full.bodies["person_1"] and base.base != FRAME.base


def test_noise_and_config_reject_bad_values() -> None:
    with pytest.raises(MocapError, match="position_std_m"):
        PoseNoise(-0.1, 0.0, seed=0)
    assert SimSettings.of(MocapConfig(name="mocap", backend="sim")).latency_ns == 0
    assert SimSettings.of(MocapConfig(name="mocap", backend="sim", backend_settings={"latency_s": 0.025})).latency_ns \
        == 25 * MS
    assert not MocapConfig(name="mocap", backend="sim").lockstep
    assert MocapConfig(name="mocap", backend="sim", lockstep=True).lockstep
    for bad in ({"latency_s": -1.0}, {"orientation_noise_std_rad": math.nan}, {"seed": -1}, {"seed": 2.0},
                {"position_noise_std_m": "0.1"}):
        with pytest.raises(ConfigError, match=f"^sim\\.{next(iter(bad))} .*: expected "):
            MocapConfig(name="mocap", backend="sim", backend_settings=bad)
    for bad in ({"lockstep": 1}, {"lockstep": "false"}):
        with pytest.raises(ConfigError, match=f"^{next(iter(bad))} .*: expected "):
            MocapConfig(name="mocap", **{"backend": "sim", **bad})
    with pytest.raises(ValueError, match="vicon"):  # not a registered backend (natnet is, since the NatNet backend)
        MocapConfig(name="mocap", backend="vicon")
    assert issubclass(MocapError, StackError) and issubclass(MocapError, ValueError)


# --- the bridge's logic, on given times -------------------------------------------------------------
def test_bridge_logic_maps_frames_and_reports_silence_and_rejects() -> None:
    logic = MocapLogic("sim", start_s=10.0)
    body = BodyPose(position=(1.0, 2.0, 0.5), quaternion=(1.0, 0.0, 0.0, 0.0))
    fields = logic.frame(MocapFrame(stamp_ns=5, base=(1.0, 2.0, 0.3), bodies={"chair_1": body}), 9, now_s=10.0)
    assert (fields.stamp_ns, fields.transmit_stamp_ns, fields.base, fields.bodies) == (5, 9, (1.0, 2.0, 0.3),
                                                                                        {"chair_1": body})
    logic.no_frame(now_s=10.0 + SILENT_S)
    assert not logic.degraded()  # silent for exactly SILENT_S: not yet
    logic.no_frame(now_s=10.0 + SILENT_S + 0.01)
    assert logic.degraded()
    logic.frame(MocapFrame(stamp_ns=6, base=(1.0, 2.0, 0.3), bodies={}), 10, now_s=11.5)
    assert not logic.degraded()
    logic.rejected(ValueError("implausible"))
    logic.rejected(ValueError("implausible"))
    assert logic.rejected_frames == 2



# --- the simulated camera's logic, on plant stamps ----------------------------------------------------
def plant_base(stamp_ns: int, x: float | None = None) -> PlantBaseState:
    x = stamp_ns / 1e9 if x is None else x
    return PlantBaseState(stamp_ns=stamp_ns, seq=0, x=x, y=0.0, yaw=0.0, vx=0.0, vy=0.0, wz=0.0)


def test_lockstep_capture_gives_one_frame_per_instant_delayed_by_the_latency_in_plant_time() -> None:
    capture = SimCapture(PoseNoise(0.0, 0.0, 0), latency_ns=20 * MS)
    frames = [capture.lockstep_frame(plant_base(k * 10 * MS), ()) for k in range(5)]
    # The first capture fills the first latency of simulated time; then each instant's capture 20 ms old.
    assert [f.stamp_ns for f in frames] == [0, 0, 0, 10 * MS, 20 * MS]
    assert capture.lockstep_frame(plant_base(40 * MS), ()) is frames[-1]  # a repeat: the same frame, no new draw
    restarted = capture.lockstep_frame(plant_base(0, x=3.0), ())  # the plant's clock went back: start over
    assert (restarted.stamp_ns, restarted.base[0]) == (0, 3.0)


def test_real_time_capture_returns_the_newest_frame_due_and_ignores_repeats() -> None:
    capture = SimCapture(PoseNoise(0.0, 0.0, 0), latency_ns=10 * MS)
    body = TrackedBody(stamp_ns=0, seq=0, name="chair_1", position=(1.0, 0.0, 0.5), quaternion=(1.0, 0.0, 0.0, 0.0))
    assert capture.read(None, ()) is None
    first = plant_base(0)
    assert capture.read(first, [body]) is None  # not due yet
    assert capture.read(first, [body]) is None  # the same state again
    frame = capture.read(plant_base(10 * MS), [body])
    assert frame is not None and frame.stamp_ns == 0 and set(frame.bodies) == {"chair_1"}


def test_the_same_seed_and_instants_give_the_same_noisy_frames() -> None:
    def run() -> list[tuple[float, float, float]]:
        capture = SimCapture(PoseNoise(0.01, 0.01, 7), latency_ns=0)
        return [capture.lockstep_frame(plant_base(k * 10 * MS), ()).base for k in range(10)]

    assert run() == run() and len(set(run())) == 10


def test_bridge_logic_withholds_an_untracked_base_and_reports_the_lost_bodies(caplog: pytest.LogCaptureFixture) -> None:
    logic = MocapLogic("natnet", start_s=0.0)
    person = BodyPose((1.0, 2.0, 1.2), (0.0, 0.0, 0.0, 1.0))
    fields = logic.frame(MocapFrame(stamp_ns=1, base=(0.5, 0.0, 0.1), bodies={"red": person}), 2, now_s=0.01)
    assert fields.base == (0.5, 0.0, 0.1) and not logic.degraded() and logic.detail() is None
    with caplog.at_level("WARNING"):
        fields = logic.frame(MocapFrame(stamp_ns=3, base=None, bodies={}, lost=("red", "base")), 4, now_s=0.02)
    assert fields.base is None and fields.bodies == {}
    assert logic.degraded() and logic.detail() == "not tracked: base, red" and logic.frames_without_base == 1
    assert "tracking lost: base, red (the base pose is withheld)" in caplog.text
    with caplog.at_level("WARNING"):
        logic.frame(MocapFrame(stamp_ns=5, base=(0.5, 0.0, 0.1), bodies={"red": person}), 6, now_s=0.03)
    assert not logic.degraded() and "tracking back: base, red" in caplog.text
    noisy = PoseNoise(0.01, 0.01, seed=1).apply(MocapFrame(stamp_ns=7, base=None, bodies={}, lost=("base",)))
    assert noisy.base is None and noisy.lost == ("base",)


def test_capture_servers_are_unicast_hosts_of_any_address_never_multicast() -> None:
    natnet = MocapConfig(name="mocap", backend="natnet", backend_settings={"host": "192.168.1.20"})
    vrpn = MocapConfig(name="mocap", backend="vrpn", backend_settings={"host": "vicon-pc"})
    assert (NatNetSettings.of(natnet).host, VrpnSettings.of(vrpn).host) == ("192.168.1.20", "vicon-pc")  # the lab's
    for backend in ("natnet", "vrpn"):
        with pytest.raises(ConfigError, match=rf"^{backend}\.host .*multicast"):
            MocapConfig(name="mocap", backend=backend, backend_settings={"host": "239.255.42.99"})
        with pytest.raises(ConfigError, match="host name or IP"):
            MocapConfig(name="mocap", backend=backend, backend_settings={"host": "two words"})


def test_the_flat_settings_of_before_are_refused_with_the_new_form() -> None:
    """Backends own their settings: ``natnet_command_port: 1511`` or ``base_body: base`` at the bridge's level is
    refused with the section it belongs in."""
    with pytest.raises(ConfigError, match=r"^natnet_command_port 1511: .*settings: \{backend: natnet, natnet: "
                                          r"\{command_port: 1511\}\}"):
        MocapConfig.profile_settings({"backend": "natnet", "natnet_command_port": 1511})
    with pytest.raises(ConfigError, match=r'^vrpn_host "vicon-pc": .*\{backend: vrpn, vrpn: \{host: "vicon-pc"\}\}'):
        MocapConfig.profile_settings({"backend": "natnet", "vrpn_host": "vicon-pc"})
    with pytest.raises(ConfigError, match=r'^base_body "base": .*\{backend: natnet, natnet: \{base_body: "base"\}\}'):
        MocapConfig.profile_settings({"backend": "natnet", "base_body": "base"})
    with pytest.raises(ConfigError, match=r"^latency_s 0.02: .*\{backend: sim, sim: \{latency_s: 0.02\}\}"):
        MocapConfig.profile_settings({"backend": "sim", "latency_s": 0.02})
    keywords = MocapConfig.profile_settings({"backend": "vrpn", "rate_hz": 50.0, "vrpn": {"port": 3884}})
    assert VrpnSettings.of(MocapConfig(name="mocap", **keywords)).port == 3884


def test_a_bad_natnet_setting_in_a_profile_is_named_at_its_line(tmp_path: Path) -> None:
    path = tmp_path / "profile.yaml"
    path.write_text("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[mocap]]\nprocesses:\n  mocap:\n"
                    "    module: mocap_bridge\n    settings:\n      backend: natnet\n      natnet:\n"
                    "        host: 192.168.1.20\n        command_port: 0\n")
    with pytest.raises(ProfileError, match=rf"^{path}:11: .*natnet\.command_port 0"):
        node_config(load_profile(path), "mocap", MocapConfig)
