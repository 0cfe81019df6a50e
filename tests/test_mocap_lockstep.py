"""The motion-capture bridge over real Zenoh on loopback, fed by a scripted plant: lockstep and transmit stamps.

The test plays simplant: it publishes PlantBaseState (and TrackedBody on the plant keys) with chosen stamps,
as a lockstep plant does between step requests, and reads what the bridge publishes.
"""

import itertools
import time

import pytest
import zenoh
from helpers import collecting, fast_peer, running, wait_until

from htmpc_stack.keys import Keys
from htmpc_stack.messages import BasePose, PlantBaseState, TrackedBody
from htmpc_stack.registry import BackendRegistry
from mocap_bridge.backend import MOCAP_BACKENDS, MocapBackend
from mocap_bridge.config import MocapConfig
from mocap_bridge.errors import MocapError
from mocap_bridge.frame import MocapFrame
from mocap_bridge.node import MocapBridge
from stackbase.errors import ConfigError

KEYS = Keys("mm1")
MS = 1_000_000
STEP_NS = 10 * MS
SETTLE_S = 0.2
"""Time for stray publications to arrive before counting them [s]."""


SIM_SETTINGS = ("latency_s", "position_noise_std_m", "orientation_noise_std_rad", "seed")
"""The ``sim`` backend's own settings (its section), apart from the bridge's."""


def bridge(router: str, **settings: object) -> MocapBridge:
    sim = {key: settings.pop(key) for key in SIM_SETTINGS if key in settings}
    settings = {"backend": "sim", "lockstep": True, "backend_settings": sim, **settings}
    return MocapBridge(MocapConfig(name="mocap", session=fast_peer(router), status_period_s=0.2, **settings))


def truth(stamp_ns: int) -> tuple[float, float, float]:
    """The scripted plant's base pose at ``stamp_ns``: a distinct pose per instant, so poses name their capture."""
    t_s = stamp_ns / 1e9
    return (1.0 + t_s, -0.5 * t_s, 0.1 + t_s)


class ScriptedPlant:
    """Publishes the plant's base state at chosen instants, and a body, as simplant does."""

    def __init__(self, session: zenoh.Session) -> None:
        self._session = session
        self._base = session.declare_publisher(KEYS.plant_state_base)
        self._seq = 0

    def state(self, stamp_ns: int, pose: tuple[float, float, float] | None = None) -> None:
        x, y, yaw = truth(stamp_ns) if pose is None else pose
        state = PlantBaseState(stamp_ns=stamp_ns, seq=self._seq, x=x, y=y, yaw=yaw, vx=0.0, vy=0.0, wz=0.0)
        self._base.put(state.encode())
        self._seq += 1

    def body(self, name: str, stamp_ns: int, position: tuple[float, float, float]) -> None:
        body = TrackedBody(stamp_ns=stamp_ns, seq=0, name=name, position=position, quaternion=(0.0, 0.0, 0.0, 1.0))
        self._session.put(KEYS.plant_body(name), body.encode())


def sent_at(poses: list, stamp_ns: int) -> list:
    """The poses published with ``transmit_stamp_ns == stamp_ns``."""
    return [pose for pose in list(poses) if pose.transmit_stamp_ns == stamp_ns]


def step(plant: ScriptedPlant, poses: list, stamp_ns: int, *, first: bool = False) -> BasePose:
    """Publish the plant instant ``stamp_ns`` once (the first until the link is up) and return its pose."""
    before = len(sent_at(poses, stamp_ns))  # an instant of an earlier run (a restart) has poses already
    if not first:
        plant.state(stamp_ns)
    retry = (lambda: plant.state(stamp_ns)) if first else None
    wait_until(lambda: len(sent_at(poses, stamp_ns)) > before, f"the pose of the instant {stamp_ns} ns", retry=retry)
    return sent_at(poses, stamp_ns)[-1]


def fields(pose: BasePose) -> tuple[int, int, float, float, float]:
    """Everything of a pose but its seq."""
    return (pose.stamp_ns, pose.transmit_stamp_ns, pose.x, pose.y, pose.yaw)


def run_instants(router: str, observer: zenoh.Session, instants: list[int], **settings: object) -> list[BasePose]:
    """Run a lockstep bridge through ``instants`` (each once, the first until linked); the pose of each."""
    plant = ScriptedPlant(observer)
    with collecting(observer, KEYS.state_base_pose, BasePose) as poses, running(bridge(router, **settings)):
        return [step(plant, poses, t, first=i == 0) for i, t in enumerate(instants)]


def test_each_plant_instant_gets_exactly_one_pose_sent_at_that_instant(router: str, observer: zenoh.Session) -> None:
    plant = ScriptedPlant(observer)
    instants = [k * STEP_NS for k in range(8)]
    node = bridge(router)
    with collecting(observer, KEYS.state_base_pose, BasePose) as poses, running(node):
        for i, t in enumerate(instants):
            pose = step(plant, poses, t, first=i == 0)
            assert (pose.stamp_ns, (pose.x, pose.y, pose.yaw)) == (t, truth(t))  # no latency: the capture of t
        time.sleep(SETTLE_S)
        assert not node.degraded()
        published = list(poses)
    later = [pose.transmit_stamp_ns for pose in published if pose.transmit_stamp_ns > 0]
    assert later == instants[1:]  # one each, in order; instant 0 may have been repeated until the link was up
    assert len({fields(pose) for pose in published if pose.transmit_stamp_ns == 0}) == 1


def test_latency_delays_the_pose_in_simulated_time_and_the_first_capture_fills_the_start(
    router: str, observer: zenoh.Session
) -> None:
    instants = [k * STEP_NS for k in range(10)]
    poses = run_instants(router, observer, instants, latency_s=0.020)
    for t, pose in zip(instants, poses, strict=True):
        capture = t - 20 * MS if t >= 20 * MS else 0  # before 20 ms: the first capture, the robot at rest
        assert (pose.transmit_stamp_ns, pose.stamp_ns) == (t, capture)
        assert (pose.x, pose.y, pose.yaw) == truth(capture)


def test_after_a_long_step_the_newest_due_capture_is_sent_until_a_newer_one_is_due(
    router: str, observer: zenoh.Session
) -> None:
    instants = [0, 10 * MS, 20 * MS, 30 * MS, 100 * MS, 110 * MS, 120 * MS]
    poses = run_instants(router, observer, instants, latency_s=0.020)
    # At 100 ms the captures up to 80 ms are due: 30 ms is the newest; 100 ms becomes due only at 120 ms.
    assert [pose.stamp_ns // MS for pose in poses] == [0, 0, 0, 10, 30, 30, 100]


def test_a_repeated_plant_instant_gets_the_same_pose_again(router: str, observer: zenoh.Session) -> None:
    plant = ScriptedPlant(observer)
    settings = {"latency_s": 0.020, "position_noise_std_m": 0.01, "orientation_noise_std_rad": 0.02, "seed": 4}
    node = bridge(router, **settings)
    with collecting(observer, KEYS.state_base_pose, BasePose) as poses, running(node):
        for i, t in enumerate(k * STEP_NS for k in range(4)):
            step(plant, poses, t, first=i == 0)
        for _ in range(3):  # the plant waits for its next step request, republishing its state
            plant.state(3 * STEP_NS)
        wait_until(lambda: len(sent_at(poses, 3 * STEP_NS)) == 4, "the pose of each repeat")
        # The next instants, up to the one that shows the capture of the repeated one, as without repeats.
        later = [fields(step(plant, poses, k * STEP_NS)) for k in range(4, 6)]
        time.sleep(SETTLE_S)
        repeats = sent_at(poses, 3 * STEP_NS)
    assert len(repeats) == 4 and len({fields(pose) for pose in repeats}) == 1
    assert repeats[0].stamp_ns == 10 * MS and repeats[0].x != truth(10 * MS)[0]  # delayed, noisy
    assert len({pose.seq for pose in repeats}) == 4  # four messages, not one seen four times
    unrepeated = run_instants(router, observer, [k * STEP_NS for k in range(6)], **settings)
    assert later == [fields(pose) for pose in unrepeated[4:]]
    assert later[-1][0] == 3 * STEP_NS  # the capture of the repeated instant: its noise was drawn once


def test_the_same_seed_and_plant_instants_give_the_same_poses(router: str, observer: zenoh.Session) -> None:
    instants = [k * STEP_NS for k in range(10)]
    settings = {"latency_s": 0.020, "position_noise_std_m": 0.01, "orientation_noise_std_rad": 0.02, "seed": 11}
    runs = [[fields(pose) for pose in run_instants(router, observer, instants, **settings)] for _ in range(2)]
    assert runs[0] == runs[1]
    assert all(x != truth(stamp)[0] for stamp, _, x, _, _ in runs[0])  # the noise is there
    other_seed = run_instants(router, observer, instants, **{**settings, "seed": 12})
    assert [fields(pose) for pose in other_seed] != runs[0]


def test_bodies_are_sent_with_the_frame_of_each_plant_instant(router: str, observer: zenoh.Session) -> None:
    plant = ScriptedPlant(observer)
    node = bridge(router)
    with (
        collecting(observer, KEYS.state_base_pose, BasePose) as poses,
        collecting(observer, KEYS.mocap_body("cup"), TrackedBody) as cups,
        running(node),
    ):
        # New instants until a frame has the cup (a repeated instant is not captured again).
        instants = itertools.count(0, STEP_NS)

        def body_and_next_instant() -> None:
            plant.body("cup", 0, (0.5, 1.0, 0.8))
            plant.state(next(instants))

        wait_until(lambda: cups, "the cup", retry=body_and_next_instant)
        t = next(instants)
        pose = step(plant, poses, t)
        wait_until(lambda: any(cup.transmit_stamp_ns == t for cup in list(cups)), "the cup of the next instant")
    cup = next(cup for cup in cups if cup.transmit_stamp_ns == t)
    assert (cup.stamp_ns, cup.position) == (pose.stamp_ns, (0.5, 1.0, 0.8)) == (t, (0.5, 1.0, 0.8))


def test_a_plant_restart_starts_over_from_its_first_capture(router: str, observer: zenoh.Session) -> None:
    plant = ScriptedPlant(observer)
    with collecting(observer, KEYS.state_base_pose, BasePose) as poses, running(bridge(router, latency_s=0.020)):
        for i, t in enumerate(k * STEP_NS for k in range(5)):
            step(plant, poses, t, first=i == 0)
        count = len(sent_at(poses, 0))
        plant.state(0, pose=(3.0, 3.0, 0.0))  # the plant restarted elsewhere: simulated time from 0 again
        wait_until(lambda: len(sent_at(poses, 0)) > count, "the pose after the restart")
        restarted = sent_at(poses, 0)[-1]
        after = step(plant, poses, STEP_NS)
    assert (restarted.stamp_ns, restarted.x, restarted.y) == (0, 3.0, 3.0)
    assert (after.stamp_ns, after.x, after.y) == (0, 3.0, 3.0)  # still within the latency: the first capture


@pytest.mark.realtime
def test_real_time_sends_each_frame_after_its_capture(router: str, observer: zenoh.Session) -> None:
    plant = ScriptedPlant(observer)
    node = bridge(router, lockstep=False)
    with collecting(observer, KEYS.state_base_pose, BasePose) as poses, running(node):
        wait_until(lambda: len(poses) >= 3, "poses", retry=lambda: plant.state(time.time_ns(), pose=(1.0, 2.0, 0.5)))
    for pose in list(poses):
        assert pose.stamp_ns > 0 and pose.transmit_stamp_ns >= pose.stamp_ns
        assert pose.transmit_stamp_ns - pose.stamp_ns < 10**9  # the bridge's clock at publication


class OnlyRealTime(MocapBackend):
    """A backend that cannot run in lockstep (no simulated time): the default of MocapBackend."""

    def read(self) -> MocapFrame | None:
        return None


def test_lockstep_needs_the_sim_backend(monkeypatch: pytest.MonkeyPatch) -> None:
    registry = BackendRegistry(MOCAP_BACKENDS.kind, {**MOCAP_BACKENDS.entries, "natnet": f"{__name__}:OnlyRealTime"})
    monkeypatch.setattr("mocap_bridge.config.MOCAP_BACKENDS", registry)
    assert not MocapConfig(name="mocap", backend="natnet").lockstep
    with pytest.raises(ConfigError, match="lockstep.*'natnet'"):
        MocapConfig(name="mocap", backend="natnet", lockstep=True)
    with pytest.raises(ConfigError, match="lockstep"):
        MocapConfig(name="mocap", backend="sim", lockstep="yes")  # type: ignore[arg-type]
    with pytest.raises(MocapError, match="lockstep"):
        OnlyRealTime().start_lockstep(lambda frame, transmit_stamp_ns: None)
