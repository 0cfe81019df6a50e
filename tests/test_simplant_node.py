"""The plant node over real Zenoh on loopback: lockstep stepping, plant keys, configuration, viewer fallback."""

import logging
import math
import time

import numpy as np
import pytest
import zenoh
from helpers import collecting, fast_peer, running, wait_until

from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    ArmJointState,
    ArmJointVelocityCommand,
    BaseTwistCommand,
    PlantBaseState,
    PlantStepAck,
    PlantStepRequest,
    StateEpoch,
    TrackedBody,
)
from htmpc_stack.profile import ProfileError, load_profile, node_config
from simplant import CHAIR_NAMES, PERSON_NAMES
from simplant.logic import (
    COMMAND_WAIT_S,
    EPOCH_BURST_S,
    EPOCH_PERIOD_S,
    EpochAnnouncements,
    HeldCommand,
    RealTimeSteps,
    StepRequests,
    plant_command,
)
from simplant.node import SimplantConfig, SimplantNode

KEYS = Keys("mm1")
STEP_NS = 10_000_000  # one 100 Hz controller period: 5 physics steps of 2 ms


def plant_node(router: str, **settings: object) -> SimplantNode:
    return SimplantNode(SimplantConfig(name="simplant", session=fast_peer(router), status_period_s=0.2, **settings))


def test_plant_keys_sit_under_the_robot_root() -> None:
    plant_keys = [KEYS.plant_state_arm, KEYS.plant_state_base, KEYS.plant_cmd_arm, KEYS.plant_cmd_base]
    assert [key.removeprefix(KEYS.root) for key in plant_keys] == [
        "/plant/state/arm",
        "/plant/state/base",
        "/plant/cmd/arm",
        "/plant/cmd/base",
    ]
    assert KEYS.plant_body("chair_1") == f"{KEYS.root}/plant/bodies/chair_1"
    assert KEYS.name_in(KEYS.plant_body("person_2"), KEYS.all_plant_bodies) == "person_2"
    assert all(zenoh.KeyExpr(KEYS.everything).includes(zenoh.KeyExpr(key)) for key in plant_keys)


def test_lockstep_advances_exactly_n_dt_per_request_and_acks_with_plant_time(
    router: str, observer: zenoh.Session
) -> None:
    node = plant_node(router, lockstep=True, rate_hz=1000.0)
    requests = observer.declare_publisher(KEYS.plant_step_request)
    commands = observer.declare_publisher(KEYS.plant_cmd_arm)
    with (
        collecting(observer, KEYS.plant_step_ack, PlantStepAck) as acks,
        collecting(observer, KEYS.plant_state_arm, ArmJointState) as states,
        running(node),
    ):
        wait_until(lambda: states, "the idle plant's state")
        time.sleep(0.2)
        assert node.sim_time_ns == 0 and node.plant.time == 0.0  # no request, no physics
        assert {state.stamp_ns for state in states} == {0}

        def step(seq: int, duration_ns: int = STEP_NS) -> None:
            requests.put(PlantStepRequest(stamp_ns=0, seq=seq, duration_ns=duration_ns).encode())

        # Discovery: a put before the link is up is lost, so repeat the first request until it is acked.
        # Repeats of a served request are acked again, never stepped again.
        wait_until(lambda: acks or step(0), "the first ack")
        time.sleep(0.05)
        retries = list(acks)
        assert node.sim_time_ns == STEP_NS
        assert {(ack.request_seq, ack.stamp_ns) for ack in retries} == {(0, STEP_NS)}
        qd = (0.0, 0.0, 0.0, 0.0, 0.0, 0.5)
        n = 40
        for seq in range(1, n + 1):
            commands.put(ArmJointVelocityCommand(stamp_ns=0, seq=seq, qd=qd).encode())
            step(seq)
            wait_until(lambda seq=seq: acks[-1].request_seq == seq, f"ack {seq}")
        served = acks[len(retries) :]
        assert [ack.request_seq for ack in served] == list(range(1, n + 1))
        assert [ack.stamp_ns for ack in served] == [(seq + 1) * STEP_NS for seq in range(1, n + 1)]
        assert node.sim_time_ns == (n + 1) * STEP_NS
        step(n)  # a retry of the last request: acked with the same time, not stepped
        wait_until(lambda: len(acks) == len(retries) + n + 1, "the repeated ack")
        assert acks[-1].stamp_ns == (n + 1) * STEP_NS and node.sim_time_ns == (n + 1) * STEP_NS
        assert node.plant.time == pytest.approx((n + 1) * STEP_NS * 1e-9, abs=1e-12)
        # The state of each stepped time is published before its ack, stamped with that time.
        wait_until(lambda: states[-1].stamp_ns == acks[-1].stamp_ns, "the last state")
        # The joint moved at the commanded rate: at most 0.5 rad/s for n steps, less the servo's response
        # and the first commands, which may arrive after the first requests.
        assert 0.75 * 0.5 * n * STEP_NS * 1e-9 < states[-1].q[5] - states[0].q[5] <= 0.5 * n * STEP_NS * 1e-9
        assert states[-1].qd[5] == pytest.approx(0.5, abs=0.01)

        step(n + 1, duration_ns=3_000_000)  # not a whole number of 2 ms steps: rejected, not acked
        step(n + 3)  # seq n + 2 never sent: counted as overwritten, this one served
        wait_until(lambda: acks[-1].request_seq == n + 3, "the request after the rejected one")
        assert node.sim_time_ns == (n + 2) * STEP_NS
        assert node.dropped_messages == 2


def test_lockstep_request_waits_for_the_commands_of_its_instant(router: str, observer: zenoh.Session) -> None:
    """A request with commands_stamp_ns steps only once both plant commands carry that stamp, and then
    applies them: the order in which the request and the commands arrive does not matter."""
    node = plant_node(router, lockstep=True, rate_hz=1000.0)
    requests = observer.declare_publisher(KEYS.plant_step_request)
    arm = observer.declare_publisher(KEYS.plant_cmd_arm)
    base = observer.declare_publisher(KEYS.plant_cmd_base)
    with collecting(observer, KEYS.plant_step_ack, PlantStepAck) as acks, running(node):
        wait_until(lambda: acks or requests.put(PlantStepRequest(stamp_ns=0, seq=0, duration_ns=STEP_NS).encode()),
                   "the link (a request without a barrier steps at once)")
        instant = STEP_NS
        requests.put(PlantStepRequest(stamp_ns=instant, seq=1, duration_ns=STEP_NS,
                                      commands_stamp_ns=instant).encode())
        arm.put(ArmJointVelocityCommand(stamp_ns=instant, seq=0, qd=(0.0,) * 5 + (0.5,)).encode())
        time.sleep(0.3)
        assert node.sim_time_ns == STEP_NS and [a.request_seq for a in acks] == [0] * len(acks)  # base missing
        base.put(BaseTwistCommand(stamp_ns=instant - 1, seq=0, vx=0.2, vy=0.0, wz=0.0).encode())
        time.sleep(0.3)
        assert node.sim_time_ns == STEP_NS  # an older base command is not the one of this instant
        base.put(BaseTwistCommand(stamp_ns=instant, seq=1, vx=0.2, vy=0.0, wz=0.0).encode())
        wait_until(lambda: acks[-1].request_seq == 1, "the ack once both commands are in")
        assert node.sim_time_ns == 2 * STEP_NS
        command = node._velocity_command()
        assert command[0] == pytest.approx(0.2) and command[-1] == pytest.approx(0.5)


@pytest.mark.realtime
def test_real_time_plant_publishes_state_and_world_bodies(router: str, observer: zenoh.Session) -> None:
    node = plant_node(router)
    assert node.config.steps_per_tick == 2
    with (
        collecting(observer, KEYS.plant_state_base, PlantBaseState) as bases,
        collecting(observer, KEYS.all_plant_bodies, TrackedBody) as bodies,
        running(node),
    ):
        wait_until(lambda: node.plant.time > 0.0, "the first tick")
        start_wall_s, start_sim_s = time.monotonic(), node.plant.time
        wait_until(lambda: len(bases) >= 50 and len(bodies) >= 50, "plant output")
        time.sleep(0.5)
        wall_s, sim_s = time.monotonic() - start_wall_s, node.plant.time - start_sim_s
        # A machine stall just before the reading leaves the plant behind until its next tick, when it catches
        # up: it must reach the wall clock within a few ticks, and never run ahead of it.
        wait_until(lambda: node.plant.time - start_sim_s >= wall_s - 0.02, "the plant catching up", timeout_s=0.3)
    assert sim_s <= wall_s + 0.02  # 500 Hz physics in step with the wall clock, never ahead
    assert {body.name for body in bodies} == set(CHAIR_NAMES + PERSON_NAMES)  # the base itself is on its own key
    assert bases[-1].stamp_ns == pytest.approx(time.time_ns(), abs=2e9)  # wall clock in real time
    assert (bases[-1].x, bases[-1].y, bases[-1].yaw) == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)
    assert node.plant.time > 0.1


def test_malformed_plant_commands_are_rejected_and_never_reach_mujoco(router: str, observer: zenoh.Session) -> None:
    node = plant_node(router, lockstep=True, rate_hz=1000.0)
    requests = observer.declare_publisher(KEYS.plant_step_request)
    bad = [
        b'{"type":"ArmJointVelocityCommand","stamp_ns":0,"seq":0,"qd":[NaN,0,0,0,0,0]}',
        b'{"type":"ArmJointVelocityCommand","stamp_ns":0,"seq":0,"qd":[0,0,0,0,0]}',
        b'{"type":"ArmJointVelocityCommand","stamp_ns":0,"seq":0,"qd":[50,0,0,0,0,0]}',
        b"\xff not json",
    ]
    with collecting(observer, KEYS.plant_step_ack, PlantStepAck) as acks, running(node):
        wait_until(
            lambda: acks
            or requests.put(PlantStepRequest(stamp_ns=0, seq=0, duration_ns=STEP_NS).encode()),
            "the first ack",
        )
        for payload in bad:
            observer.put(KEYS.plant_cmd_arm, payload)
        wait_until(lambda: node.dropped_messages == len(bad), "the rejections")
        for seq in range(1, 11):
            requests.put(PlantStepRequest(stamp_ns=0, seq=seq, duration_ns=STEP_NS).encode())
            wait_until(lambda seq=seq: acks[-1].request_seq == seq, f"ack {seq}")
    assert not np.any(node.plant.mj_data.ctrl)
    assert np.max(np.abs(node.plant.state().v)) < 1e-3


def test_viewer_without_a_display_warns_and_runs_headless(
    router: str, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with caplog.at_level(logging.WARNING):
        node = plant_node(router, viewer=True)
    with running(node):
        wait_until(lambda: node.plant.time > 0.05, "physics")
    assert "viewer requested, but no display" in caplog.text and "headless" in caplog.text


def test_settings_are_checked_with_the_valid_alternatives(tmp_path) -> None:  # noqa: ANN001
    config = SimplantConfig(name="simplant")
    assert (config.rate_hz, config.timestep_s, config.lockstep, config.viewer) == (250.0, 0.002, False, False)
    with pytest.raises(ValueError, match="whole number of 0.002 s physics steps, e.g. rate_hz 500, 250 or 100"):
        SimplantConfig(name="simplant", rate_hz=200.0)
    assert SimplantConfig(name="simplant", rate_hz=200.0, lockstep=True).lockstep  # lockstep: any poll rate
    with pytest.raises(ValueError, match="timestep_s"):
        SimplantConfig(name="simplant", timestep_s=0.0)
    with pytest.raises(ValueError, match="lockstep"):
        SimplantConfig(name="simplant", lockstep="yes")  # type: ignore[arg-type]
    profile = tmp_path / "profile.yaml"
    profile.write_text(
        "robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[simplant]]\n"
        "processes:\n  simplant: {module: simplant.node, settings: {lockstep: true, viewr: true}}\n"
    )
    with pytest.raises(ProfileError, match=r"unknown settings \['viewr'\]; valid: .*'viewer'"):
        node_config(load_profile(profile), "simplant", SimplantConfig)
    assert math.isclose(SimplantConfig(name="simplant").steps_per_tick * 0.002 * 250.0, 1.0)


# --- the plant process's logic, on given times ----------------------------------------------------------
LOG = logging.getLogger("test")


def test_a_command_is_held_for_its_timeout_of_plant_time_then_zero() -> None:
    held: HeldCommand[ArmJointVelocityCommand] = HeldCommand("plant/cmd/arm", 0.5, LOG)
    command = ArmJointVelocityCommand(stamp_ns=0, seq=0, qd=(0.1,) * 6)
    assert held.current(None, 0.0) is None
    assert held.current(command, 1.0) is command and held.current(command, 1.5) is command
    assert held.current(command, 1.51) is None  # 0.5 s of plant time without a new command
    newer = ArmJointVelocityCommand(stamp_ns=1, seq=1, qd=(0.2,) * 6)
    assert held.current(newer, 2.0) is newer


def test_the_plant_command_turns_the_base_twist_into_world_rates() -> None:
    twist = BaseTwistCommand(stamp_ns=0, seq=0, vx=0.2, vy=0.0, wz=0.1)
    arm = ArmJointVelocityCommand(stamp_ns=0, seq=0, qd=(0.0,) * 5 + (0.5,))
    command = plant_command(twist, arm, math.pi / 2)
    np.testing.assert_allclose(command[:3], [0.0, 0.2, 0.1], atol=1e-12)  # forward at yaw pi/2 is world +y
    assert command[-1] == 0.5 and not np.any(plant_command(None, None, 0.0))


def test_real_time_steps_keep_up_with_the_clock_and_drop_a_long_stall() -> None:
    steps = RealTimeSteps(rate_hz=250.0, steps_per_tick=2, log=LOG)
    assert steps.due(100.0) == 2  # the first tick
    assert steps.due(100.004) == 2
    assert steps.due(100.004 + 0.012) == 3 * 2  # a late tick catches up on the ticks it missed
    assert steps.due(100.016 + 1.0) == 2  # a stall beyond MAX_CATCH_UP_S is dropped, not replayed
    assert steps.due(100.016 + 1.004) == 2


def request(seq: int, duration_ns: int = STEP_NS, commands_stamp_ns: int = 0, stamp_ns: int = 0) -> PlantStepRequest:
    return PlantStepRequest(stamp_ns=stamp_ns, seq=seq, duration_ns=duration_ns, commands_stamp_ns=commands_stamp_ns)


def test_step_requests_step_once_ack_repeats_and_count_the_lost() -> None:
    requests = StepRequests(timestep_ns=2_000_000, log=LOG)
    first = request(0)
    assert requests.pending(first, -1) and requests.due(first, -1, 0.0) == (STEP_NS // 2_000_000, first)
    assert not requests.pending(first, -1) and requests.due(first, -1, 0.0) == (0, None)  # seen
    again = request(0)  # a retry of the served request: acked again, not stepped
    assert requests.due(again, -1, 0.0) == (0, again)
    assert requests.due(request(1, duration_ns=3_000_000), -1, 0.0) == (0, None)  # not whole steps: rejected
    later = request(3)  # seq 2 never came: overwritten
    assert requests.due(later, -1, 0.0)[0] > 0 and requests.rejected == 2


def test_a_step_request_waits_for_the_commands_of_its_instant_then_goes_on_after_a_while() -> None:
    requests = StepRequests(timestep_ns=2_000_000, log=LOG)
    waiting = request(0, commands_stamp_ns=10 * STEP_NS)
    assert not requests.pending(waiting, 10 * STEP_NS - 1)
    assert requests.due(waiting, 10 * STEP_NS - 1, 50.0) == (0, None)
    assert requests.due(waiting, 10 * STEP_NS - 1, 50.0 + COMMAND_WAIT_S - 0.01) == (0, None)
    assert requests.pending(waiting, 10 * STEP_NS)
    assert requests.due(waiting, 10 * STEP_NS, 50.0 + 0.1)[1] is waiting  # both commands are in
    stuck = request(1, commands_stamp_ns=20 * STEP_NS)
    assert requests.due(stuck, -1, 60.0) == (0, None)
    assert requests.due(stuck, -1, 60.0 + COMMAND_WAIT_S)[1] is stuck  # served with the commands held


def test_the_plant_announces_its_epoch_at_every_tick_at_first_then_once_a_period() -> None:
    announcements = EpochAnnouncements(start_s=10.0)
    ticks = [10.0 + 0.004 * k for k in range(round(6.0 / 0.004))]  # 6 s of 250 Hz ticks
    due = [t for t in ticks if announcements.due(t)]
    burst = [t for t in due if t < 10.0 + EPOCH_BURST_S]
    assert len(burst) == round(EPOCH_BURST_S / 0.004)  # every tick of the burst
    later = [t for t in due if t >= 10.0 + EPOCH_BURST_S]
    assert np.diff([burst[-1], *later]) == pytest.approx(EPOCH_PERIOD_S, abs=0.004)
    assert len(later) == 4


def test_a_started_plant_announces_its_epoch_on_a_stack_key(
    router: str, observer: zenoh.Session
) -> None:
    node = plant_node(router, lockstep=True, rate_hz=500.0)
    with (
        collecting(observer, KEYS.all_state_epochs, StateEpoch) as epochs,
        collecting(observer, KEYS.plant_state_arm, ArmJointState) as states,
        running(node),
    ):
        wait_until(lambda: epochs and states, "the plant's epoch and state")
    assert {(e.source, e.since_ns) for e in epochs} == {("simplant", 0)}  # lockstep: simulated time from 0
    assert len({e.epoch for e in epochs}) == 1 and "plant started" in epochs[0].reason
