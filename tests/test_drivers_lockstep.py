"""The drivers' event-driven paths over real Zenoh on loopback, against a scripted plant.

The test plays simplant: it publishes ``plant/state/*`` with chosen stamps and reads what the driver (run on
a thread) sends on ``plant/cmd/*`` and publishes on its state key. Real time: readings are published as they
arrive, decimated by their stamps. Lockstep: each command is forwarded as it arrives, with its own stamps,
limited over the time between stamps; every plant state is forwarded, repeats included; no watchdog; zero
once on shutdown.
"""

from __future__ import annotations

import random
import statistics
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import pytest
import zenoh
from helpers import fast_peer, running, wait_until

from drivers.ridgeback.config import RidgebackConfig
from drivers.ridgeback.node import RidgebackDriver
from drivers.ur10.backend import ARM_BACKENDS
from drivers.ur10.config import UR10Config
from drivers.ur10.limits import UR10_LIMITS
from drivers.ur10.node import UR10Driver
from drivers.velocity_driver import VelocityDriver
from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    ArmJointState,
    ArmJointVelocityCommand,
    BaseOdometry,
    BaseTwistCommand,
    Message,
    PlantBaseState,
    decode,
)
from mm_description.limits import BASE_MAX_ACCELERATION_M_S2 as MAX_ACCELERATION_M_S2
from stackbase.errors import ConfigError

KEYS = Keys("mm1")
MS = 1_000_000  # [ns]
WARM_UP_NS = 1 * MS
"""Stamp of the plant state repeated until the driver's output shows the link is up (a put before is lost)."""
ARM_A_MAX = UR10_LIMITS.max_acceleration[0]  # base joint [rad/s^2]


@dataclass(frozen=True)
class Got:
    """A decoded message and when the test received it [ns, wall clock]."""

    wall_ns: int
    message: Message


@contextmanager
def collecting(session: zenoh.Session, key: str, msg_type: type[Message]) -> Iterator[list[Got]]:
    """Every message on ``key``, decoded on Zenoh's thread, in arrival order."""
    received: list[Got] = []

    def on_sample(sample: zenoh.Sample) -> None:
        wall_ns = time.time_ns()
        received.append(Got(wall_ns, decode(sample.payload.to_bytes(), msg_type)))

    subscriber = session.declare_subscriber(key, on_sample)
    try:
        yield received
    finally:
        subscriber.undeclare()


def lossless_publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """An express publisher that blocks instead of dropping when the link is busy (Zenoh drops a put it cannot
    queue within about 1 ms): the test's script reaches the driver whole, however loaded the machine."""
    return session.declare_publisher(key, express=True, congestion_control=zenoh.CongestionControl.BLOCK)


@dataclass(frozen=True)
class Case:
    """One driver against its part of the plant."""

    name: str
    make: Callable[[str, bool], VelocityDriver]
    plant_key: str
    plant_state: Callable[[int, int], Message]
    state_key: str
    state_type: type[Message]
    keeps_every: int  # real time: one plant reading in this many (250 Hz plant)


ARM = Case(
    "ur10",
    lambda router, lockstep: UR10Driver(
        UR10Config(name="ur10", backend="sim", lockstep=lockstep, session=fast_peer(router), status_period_s=0.2)
    ),
    KEYS.plant_state_arm,
    lambda stamp_ns, seq: ArmJointState(stamp_ns=stamp_ns, seq=seq, q=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6), qd=(0.0,) * 6),
    KEYS.state_arm_joints,
    ArmJointState,
    2,
)
BASE = Case(
    "ridgeback",
    lambda router, lockstep: RidgebackDriver(
        RidgebackConfig(name="ridgeback", backend="sim", lockstep=lockstep, session=fast_peer(router),
                        status_period_s=0.2)
    ),
    KEYS.plant_state_base,
    lambda stamp_ns, seq: PlantBaseState(stamp_ns=stamp_ns, seq=seq, x=1.0, y=2.0, yaw=0.5, vx=0.3, vy=0.0, wz=0.1),
    KEYS.state_base_odom,
    BaseOdometry,
    5,
)


class ScriptedPlant:
    """Publishes plant states with the stamps the test chooses, as simplant would."""

    def __init__(self, session: zenoh.Session, case: Case) -> None:
        self._publisher = lossless_publisher(session, case.plant_key)
        self._make = case.plant_state
        self._seq = 0

    def publish(self, stamp_ns: int) -> None:
        self._publisher.put(self._make(stamp_ns, self._seq).encode())
        self._seq += 1

    def link_up(self, published: list[Got]) -> None:
        """Repeat the warm-up state until the driver publishes it."""
        wait_until(lambda: published, "the driver's first state", retry=lambda: self.publish(WARM_UP_NS))


def stamps_after_warm_up(published: list[Got]) -> list[int]:
    return [got.message.stamp_ns for got in list(published) if got.message.stamp_ns != WARM_UP_NS]


# Real time.


@pytest.mark.parametrize("case", [ARM, BASE], ids=lambda case: case.name)
def test_readings_are_decimated_by_their_stamps_whatever_their_arrival_times(
    router: str, observer: zenoh.Session, case: Case
) -> None:
    rng = random.Random(3)
    plant = ScriptedPlant(observer, case)
    start_ns, restart_ns = 10_000 * MS, 100 * MS
    run = [start_ns + 4 * MS * k for k in range(60)]  # 250 Hz on the plant's clock
    after_restart = [restart_ns + 4 * MS * k for k in range(30)]  # the plant restarted: its clock went back
    with collecting(observer, case.state_key, case.state_type) as published, running(case.make(router, False)):
        plant.link_up(published)
        for stamp_ns in run + after_restart:  # in bursts with pauses: nothing like the plant's own pace
            plant.publish(stamp_ns)
            if rng.random() < 0.3:
                time.sleep(rng.uniform(0.0, 0.03))
        expected = run[:: case.keeps_every] + after_restart[:: case.keeps_every]
        wait_until(lambda: len(stamps_after_warm_up(published)) >= len(expected), "the decimated readings")
        time.sleep(0.1)  # nothing more comes
        assert stamps_after_warm_up(published) == expected


@pytest.mark.realtime
def test_readings_are_published_on_arrival_not_at_the_next_tick(router: str, observer: zenoh.Session) -> None:
    """Readings at random times, each more than a driver period apart: every one is published at once.

    Forwarding at the 125 Hz tick would delay each by a uniform 0-8 ms, a median of about 4 ms.
    """
    rng = random.Random(5)
    plant = ScriptedPlant(observer, ARM)
    with collecting(observer, ARM.state_key, ARM.state_type) as published, running(ARM.make(router, False)), \
            collecting(observer, KEYS.plant_state_arm, ArmJointState) as raw:
        plant.link_up(published)
        stamps = []
        for _ in range(100):
            time.sleep(rng.uniform(0.009, 0.015))
            stamps.append(time.time_ns())
            plant.publish(stamps[-1])
        wait_until(lambda: len(stamps_after_warm_up(published)) >= len(stamps), "every reading")
        got = [got for got in list(published) if got.message.stamp_ns != WARM_UP_NS]
    assert [item.message.stamp_ns for item in got] == stamps
    # Against the same run's baseline, the plant's own messages as this test receives them (the machine's load
    # shows in both): forwarding at the 125 Hz tick would add a median of about 4 ms to it.
    delays_ms = [(item.wall_ns - item.message.stamp_ns) / MS for item in got]
    baseline_ms = [(item.wall_ns - item.message.stamp_ns) / MS for item in raw if item.message.stamp_ns in set(stamps)]
    added_ms = statistics.median(delays_ms) - statistics.median(baseline_ms)
    assert added_ms < 3.0, (statistics.quantiles(delays_ms, n=10), statistics.quantiles(baseline_ms, n=10))


# Lockstep.


def test_lockstep_forwards_each_command_with_its_stamps_limited_over_the_stamp_step(
    router: str, observer: zenoh.Session
) -> None:
    start_ns, period_s = 5_000 * MS, 1.0 / 125.0
    assert ARM_A_MAX * (0.010 + 2 * period_s) < 1.0  # the 1 rad/s steps below are rate-limited throughout
    commands = lossless_publisher(observer, KEYS.cmd_arm_joint_velocity)

    def command(seq: int, stamp_ns: int, qd0: float, source_stamp_ns: int) -> None:
        message = ArmJointVelocityCommand(
            stamp_ns=stamp_ns, seq=seq, qd=(qd0, 0.0, 0.0, 0.0, 0.0, 0.0), source_stamp_ns=source_stamp_ns
        )
        commands.put(message.encode())

    def forwarded(count: int) -> ArmJointVelocityCommand:
        wait_until(lambda: len(sent) >= count, f"{count} plant commands")
        assert len(sent) == count
        message = sent[-1].message
        assert isinstance(message, ArmJointVelocityCommand)
        return message

    with collecting(observer, KEYS.plant_cmd_arm, ArmJointVelocityCommand) as sent:
        with running(ARM.make(router, True)):
            wait_until(lambda: sent, "the first command forwarded", retry=lambda: command(0, start_ns, 0.0, 11))
            time.sleep(0.3)  # far beyond the watchdog's 0.2 s: it does not apply, nor do periodic sends
            assert {(got.message.stamp_ns, got.message.source_stamp_ns) for got in sent} == {(start_ns, 11)}
            count = len(sent)

            # A step beyond the acceleration bound, 10 ms of simulated time later (0.3 s of wall time).
            command(1, start_ns + 10 * MS, 1.0, 22)
            first = forwarded(count + 1)
            assert (first.stamp_ns, first.source_stamp_ns) == (start_ns + 10 * MS, 22)
            assert first.qd == pytest.approx((ARM_A_MAX * 0.010, 0.0, 0.0, 0.0, 0.0, 0.0), rel=1e-9, abs=1e-12)

            # A gap of 1 s of simulated time: the step is capped at two periods.
            command(2, start_ns + 1010 * MS, 1.0, 33)
            second = forwarded(count + 2)
            assert (second.stamp_ns, second.source_stamp_ns) == (start_ns + 1010 * MS, 33)
            assert second.qd[0] == pytest.approx(ARM_A_MAX * (0.010 + 2 * period_s), rel=1e-9)

            # A stamp that goes back (the controller restarted): no time to accelerate in; the output holds.
            command(3, start_ns, 1.0, 44)
            third = forwarded(count + 3)
            assert (third.stamp_ns, third.source_stamp_ns, third.qd) == (start_ns, 44, second.qd)
            time.sleep(0.3)
            assert len(sent) == count + 3
        # Shutdown: zero once, stamped with the latest simulated time seen (no plant state here: the last command's).
        stop = forwarded(count + 4)
        assert (stop.stamp_ns, stop.qd) == (start_ns, (0.0,) * 6)
        time.sleep(0.1)
        assert len(sent) == count + 4


def test_lockstep_base_commands_keep_their_stamps_and_shutdown_zero_follows_the_plant_clock(
    router: str, observer: zenoh.Session
) -> None:
    plant = ScriptedPlant(observer, BASE)
    commands = lossless_publisher(observer, KEYS.cmd_base_twist)
    with collecting(observer, KEYS.plant_cmd_base, BaseTwistCommand) as sent:
        with collecting(observer, BASE.state_key, BASE.state_type) as published, running(BASE.make(router, True)):
            twist = BaseTwistCommand(stamp_ns=100 * MS, seq=0, vx=0.5, vy=0.0, wz=0.0, source_stamp_ns=90 * MS)
            wait_until(lambda: sent, "the command forwarded", retry=lambda: commands.put(twist.encode()))
            first = sent[0].message
            assert isinstance(first, BaseTwistCommand)
            assert (first.stamp_ns, first.source_stamp_ns) == (100 * MS, 90 * MS)
            # The first command: one nominal period (20 ms) of acceleration.
            assert (first.vx, first.vy, first.wz) == pytest.approx((MAX_ACCELERATION_M_S2 * 0.020, 0.0, 0.0))
            plant.link_up(published)
            plant.publish(120 * MS)  # the plant stepped
            wait_until(lambda: published[-1].message.stamp_ns == 120 * MS, "the state after the step")
            count = len(sent)
        wait_until(lambda: len(sent) > count, "the zero on shutdown")
        time.sleep(0.1)
    stop = sent[-1].message
    assert isinstance(stop, BaseTwistCommand)
    # After the step: one zero at the plant's newest stamp. Before it, at most late copies of the first command
    # (the retry above may have put it again; each is forwarded with its own stamp, 100 ms).
    late = [got.message for got in sent[count:-1]]
    assert all(isinstance(m, BaseTwistCommand) and m.stamp_ns == 100 * MS for m in late), late
    assert (stop.stamp_ns, stop.vx, stop.vy, stop.wz) == (120 * MS, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("case", [ARM, BASE], ids=lambda case: case.name)
def test_lockstep_forwards_every_plant_state_as_read_repeats_included(
    router: str, observer: zenoh.Session, case: Case
) -> None:
    plant = ScriptedPlant(observer, case)
    script = [2 * MS, 4 * MS, 4 * MS, 4 * MS, 6 * MS, 6 * MS]  # faster than the driver's rate, and waiting
    with collecting(observer, case.state_key, case.state_type) as published, running(case.make(router, True)):
        plant.link_up(published)
        for stamp_ns in script:
            plant.publish(stamp_ns)
        wait_until(lambda: len(stamps_after_warm_up(published)) >= len(script), "every plant state")
        time.sleep(0.1)
        assert stamps_after_warm_up(published) == script
    state = published[-1].message
    if isinstance(state, ArmJointState):
        assert state.q == (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
    else:
        assert isinstance(state, BaseOdometry)
        assert (state.vx, state.vy, state.wz, state.x) == (0.3, 0.0, 0.1, None)


# Configuration.


def test_lockstep_is_a_setting_of_the_sim_backend_only() -> None:
    assert not UR10Config(name="ur10", backend="rtde").lockstep
    assert UR10Config(name="ur10", backend="sim", lockstep=True).lockstep
    assert ARM_BACKENDS.load("sim").supports_lockstep and not ARM_BACKENDS.load("rtde").supports_lockstep
    with pytest.raises(ConfigError, match="^lockstep: only the 'sim' backend .*not 'rtde'"):
        UR10Config(name="ur10", backend="rtde", lockstep=True)
    with pytest.raises(ConfigError, match="^lockstep 'yes': expected true or false"):
        RidgebackConfig(name="ridgeback", backend="sim", lockstep="yes")  # type: ignore[arg-type]

