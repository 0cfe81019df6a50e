"""htmpc_stack.node over real Zenoh: a router and peer nodes on a free loopback port, no mocks."""

import json
import math
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import pytest
import zenoh
from helpers import LEASE_MS, FakeSample, fast_peer, running, wait_until

from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    ArmJointState,
    ArmJointVelocityCommand,
    BasePose,
    MessageError,
    NodeStatus,
    TrackedBody,
    decode,
)
from htmpc_stack.node import Node, NodeConfig
from htmpc_stack.runtime import PhaseLock, TickSchedule

KEYS = Keys("mm1")
Q_HOME = (math.pi / 2, -math.pi / 4, math.pi / 2, -math.pi / 4, math.pi / 2, 0.417 * math.pi)


def node_config(router: str, name: str, rate_hz: float = 100.0) -> NodeConfig:
    return NodeConfig(name=name, rate_hz=rate_hz, session=fast_peer(router), status_period_s=0.2)


@contextmanager
def collecting(session: zenoh.Session, key: str, *, liveliness: bool = False) -> Iterator[list[zenoh.Sample]]:
    """Samples (or liveliness changes, with history) on ``key``, gathered from Zenoh's thread."""
    samples: list[zenoh.Sample] = []
    if liveliness:
        subscriber = session.liveliness().declare_subscriber(key, samples.append, history=True)
    else:
        subscriber = session.declare_subscriber(key, samples.append)
    try:
        yield samples
    finally:
        subscriber.undeclare()


class ArmDriver(Node):
    """Publishes the arm state every tick, receives velocity commands, counts shutdowns."""

    def __init__(self, config: NodeConfig) -> None:
        super().__init__(config)
        self.state = self.publisher(self.keys.state_arm_joints, ArmJointState)
        self.commands = self.subscribe(self.keys.cmd_arm_joint_velocity, ArmJointVelocityCommand)
        self.shutdowns = 0

    def step(self) -> None:
        self.state.publish(q=Q_HOME, qd=(0.0,) * 6)

    def on_shutdown(self) -> None:
        self.shutdowns += 1


class Controller(Node):
    """Commands joint velocities proportional to the seq of the latest arm state it received."""

    def __init__(self, config: NodeConfig) -> None:
        super().__init__(config)
        self.arm = self.subscribe(self.keys.state_arm_joints, ArmJointState)
        self.command = self.publisher(self.keys.cmd_arm_joint_velocity, ArmJointVelocityCommand, express=True)

    def step(self) -> None:
        state = self.arm.get()
        if state is not None:
            self.command.publish(qd=(1e-3 * (state.seq % 1000),) * 6)


def test_messages_flow_between_two_peer_nodes(router: str, observer: zenoh.Session) -> None:
    driver = ArmDriver(node_config(router, "driver"))
    controller = Controller(node_config(router, "controller"))
    with collecting(observer, KEYS.state_arm_joints) as raw, running(driver), running(controller):
        wait_until(lambda: controller.arm.received >= 20 and driver.commands.received >= 20, "traffic")
        state, command = controller.arm.get(), driver.commands.get()
        assert state is not None and command is not None
        assert state.q == Q_HOME and state.seq >= 19 and command.seq >= 19
        assert 0 < controller.arm.age_s() < 1.0
        wait_until(lambda: raw, "a raw sample")
    assert str(raw[0].encoding) == "application/json;ArmJointState"
    seqs = [decode(sample.payload.to_bytes(), ArmJointState).seq for sample in raw]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # in order, none lost
    assert driver.dropped_messages == controller.dropped_messages == 0


def test_publish_validates_before_sending(router: str) -> None:
    node = Node(node_config(router, "publisher"))
    try:
        publisher = node.publisher(KEYS.state_base_pose, BasePose)
        assert publisher.publish(x=1.0, y=2.0, yaw=0.5, stamp_ns=7) == BasePose(
            stamp_ns=7, seq=0, x=1.0, y=2.0, yaw=0.5
        )
        with pytest.raises(MessageError, match=r"BasePose\.yaw: nan: expected a number in"):
            publisher.publish(x=1.0, y=2.0, yaw=math.nan)
        assert publisher.publish(x=1.0, y=2.0, yaw=0.5).seq == 1  # nothing was sent for the bad one
    finally:
        node.close()


def test_liveliness_token_lives_exactly_while_the_node_runs(router: str, observer: zenoh.Session) -> None:
    with collecting(observer, KEYS.all_alive, liveliness=True) as changes:
        driver = ArmDriver(node_config(router, "driver"))
        with running(driver):
            wait_until(lambda: changes, "the token")
        wait_until(lambda: len(changes) == 2, "the token to go")
    assert [(KEYS.name_in(str(c.key_expr), KEYS.all_alive), c.kind) for c in changes] == [
        ("driver", zenoh.SampleKind.PUT),
        ("driver", zenoh.SampleKind.DELETE),
    ]
    assert driver.shutdowns == 1


@pytest.mark.realtime
def test_status_reports_rate_and_lifecycle(router: str, observer: zenoh.Session) -> None:
    with collecting(observer, KEYS.status("driver")) as raw:
        driver = ArmDriver(node_config(router, "driver", rate_hz=50.0))
        with running(driver):
            wait_until(lambda: len(raw) >= 5, "status reports")
        wait_until(lambda: decode(raw[-1].payload.to_bytes(), NodeStatus).state == "stopping", "stopping")
    reports = [decode(sample.payload.to_bytes(), NodeStatus) for sample in raw]
    rates = [report.rate_hz for report in reports if report.state in ("running", "degraded")]
    assert len(rates) >= 2 and all(report.node == "driver" for report in reports)
    # Never faster than the schedule; slower on a loaded machine (at least 60 % of nominal). One tick more
    # or less in a 0.2 s status window reads as +-5 Hz, so single windows get that much room.
    assert 30.0 <= statistics.median(rates) <= 50.5 and max(rates) < 56.0, rates
    assert [report.seq for report in reports] == list(range(reports[0].seq, reports[0].seq + len(reports)))


def test_malformed_payloads_are_counted_and_do_not_stop_the_node(
    router: str, observer: zenoh.Session, caplog: pytest.LogCaptureFixture
) -> None:
    def arm_state(seq: int, **changes: object) -> bytes:
        obj = json.loads(ArmJointState(stamp_ns=1, seq=seq, q=Q_HOME, qd=(0.0,) * 6).encode())
        return json.dumps({**obj, **changes}).encode()

    bad = [
        b"\x00\xff\xfe garbage",
        b"{}",
        arm_state(1, q=[math.nan] * 6),  # json.dumps writes the NaN literal
        arm_state(2, qd=[0.0] * 5),
        arm_state(3, q=[100.0] * 6),
        arm_state(4, type="BasePose"),
        BasePose(stamp_ns=1, seq=5, x=0.0, y=0.0, yaw=0.0).encode(),
    ]
    controller = Controller(node_config(router, "controller"))
    with collecting(observer, KEYS.status("controller")) as raw, running(controller):
        wait_until(
            lambda: controller.arm.received, "link", retry=lambda: observer.put(KEYS.state_arm_joints, arm_state(0))
        )
        for payload in bad:
            observer.put(KEYS.state_arm_joints, payload)
        observer.delete(KEYS.state_arm_joints)  # a DELETE is no payload: ignored, not rejected
        observer.put(KEYS.state_arm_joints, arm_state(99))
        wait_until(lambda: (state := controller.arm.get()) is not None and state.seq == 99, "the valid marker")
        assert controller.arm.rejected == controller.dropped_messages == len(bad)
        reports = lambda: [decode(s.payload.to_bytes(), NodeStatus) for s in list(raw)]  # noqa: E731
        wait_until(lambda: any(r.dropped_messages == len(bad) for r in reports()), "a status with the drops")
    assert any(report.state == "degraded" for report in reports())
    assert "rejected a payload" in caplog.text  # logged once per second, not once per payload
    assert caplog.text.count("rejected a payload") < len(bad)


def test_wildcard_subscription_keeps_the_newest_message_per_key(router: str, observer: zenoh.Session) -> None:
    node = Node(node_config(router, "planner"))
    try:
        bodies = node.subscribe(KEYS.all_bodies, TrackedBody)
        assert bodies.get() is None and bodies.age_s() == math.inf

        def put(name: str, seq: int) -> None:
            body = TrackedBody(stamp_ns=1, seq=seq, name=name, position=(seq, 0, 1), quaternion=(0, 0, 0, 1))
            observer.put(KEYS.mocap_body(name), body.encode())

        wait_until(lambda: bodies.received, "link", retry=lambda: put("cup", 0))
        put("person1", 1)
        put("cup", 2)
        wait_until(lambda: len(bodies.by_key()) == 2 and bodies.by_key()[KEYS.mocap_body("cup")].seq == 2, "both")
        assert bodies.by_key()[KEYS.mocap_body("person1")].name == "person1"
    finally:
        node.close()


def test_tick_schedule_counts_overruns_and_skips_without_drift() -> None:
    schedule = TickSchedule(period_s=0.25, start_s=10.0)  # binary fractions: exact arithmetic
    assert schedule.due_s == 10.0
    assert not schedule.done(10.05) and schedule.due_s == 10.25  # quick tick
    assert not schedule.done(10.5) and schedule.due_s == 10.5  # ends exactly as the next is due
    assert schedule.done(10.8) and schedule.due_s == 11.0  # overran: 10.75 skipped
    assert not schedule.done(11.2) and schedule.due_s == 11.25  # back on the grid
    assert schedule.done(12.1) and schedule.due_s == 12.25  # one miss however long the overrun
    assert not schedule.done(12.45) and schedule.due_s == 12.5  # late in its slot: the grid holds


def test_tick_schedule_reports_skipped_ticks_and_shifts_only_later() -> None:
    schedule = TickSchedule(period_s=0.25, start_s=10.0)
    assert schedule.skip_to(10.1) == 0 and schedule.due_s == 10.25
    assert schedule.skip_to(11.1) == 3 and schedule.due_s == 11.25  # 10.5, 10.75 and 11.0 skipped
    schedule.shift(0.125)
    assert schedule.due_s == 11.375 and schedule.skip_to(11.4) == 0 and schedule.due_s == 11.625
    with pytest.raises(ValueError, match="later"):
        schedule.shift(-0.01)


@pytest.mark.parametrize("phase_s", [0.0002, 0.003, 0.0065, 0.0079])
def test_phase_lock_brings_the_awaited_sample_just_after_the_tick(phase_s: float) -> None:
    """50 Hz ticks waiting for 125 Hz samples: whatever the initial phase, the grid settles where the shorter
    of the two alternating waits is about the target, and stays there."""
    input_period, tick_period = 0.008, 0.02
    lock = PhaseLock(target_s=0.0005, tolerance_s=0.001)
    schedule = TickSchedule(tick_period, start_s=0.0)
    waits = []
    for _ in range(40):
        due = schedule.due_s
        arrival = phase_s + math.ceil((due - phase_s) / input_period) * input_period  # first sample at/after due
        waits.append(arrival - due)
        schedule.skip_to(due + 0.001)
        schedule.shift(lock.observe(arrival - due))
    settled = waits[-20:]
    assert min(settled) <= 0.0005 + 0.001 + 1e-9
    assert max(settled) <= 0.0045 + 0.001 + 1e-9  # the other tick waits the 4 ms beat of the two periods
    assert lock.observe(None) == 0.0  # a gap in the input: nothing to correct, the pattern is relearnt


class Worker(Node):
    """Records tick start times; works ``work_s(tick)`` [s] per tick; stops itself after ``last`` ticks."""

    def __init__(self, config: NodeConfig, work_s: Callable[[int], float], last: int) -> None:
        super().__init__(config)
        self.work_s, self.last = work_s, last
        self.ticks: list[float] = []

    def step(self) -> None:
        self.ticks.append(time.monotonic())
        time.sleep(self.work_s(len(self.ticks)))
        if len(self.ticks) == self.last:
            self.stop()


def test_overrunning_ticks_are_counted_and_reported(router: str, observer: zenoh.Session) -> None:
    # Every tick works a quarter period (a loop that sleeps one period after its work would drift off
    # the grid at once); ticks 3 and 7 work 1.5 periods. Assertions leave room for late wake-ups.
    period_s = 0.1
    with collecting(observer, KEYS.status("worker")) as raw:
        node = Worker(
            node_config(router, "worker", rate_hz=1 / period_s),
            work_s=lambda tick: (1.5 if tick in (3, 7) else 0.25) * period_s,
            last=10,
        )
        node.run(handle_signals=False)
        wait_until(lambda: raw and decode(raw[-1].payload.to_bytes(), NodeStatus).state == "stopping", "stop")
    assert node.deadline_misses >= 2  # exactly 2 unless the machine stalls the loop for > 75 ms
    slots = [(t - node.ticks[0]) / period_s for t in node.ticks]
    assert statistics.median(slot - round(slot) for slot in slots) < 0.1, slots  # on the grid
    assert round(slots[-1]) >= 11  # the two overruns each cost a slot
    reports = [decode(sample.payload.to_bytes(), NodeStatus) for sample in raw]
    assert reports[-1].deadline_misses == node.deadline_misses
    assert "degraded" in {report.state for report in reports}


class Faulty(ArmDriver):
    """Fails on its third tick."""

    ticks = 0

    def step(self) -> None:
        self.ticks += 1
        if self.ticks == 3:
            raise RuntimeError("controller bug")


def test_a_failing_step_still_shuts_down_cleanly(router: str, observer: zenoh.Session) -> None:
    with collecting(observer, KEYS.all_alive, liveliness=True) as changes:
        node = Faulty(node_config(router, "faulty"))
        with pytest.raises(RuntimeError, match="controller bug"):
            node.run(handle_signals=False)
        wait_until(lambda: changes and changes[-1].kind == zenoh.SampleKind.DELETE, "the token to go")
    assert node.shutdowns == 1


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_signal_stops_the_loop_and_closes(router: str, observer: zenoh.Session, signum: int) -> None:
    previous = signal.getsignal(signum)
    driver = ArmDriver(node_config(router, "driver"))
    with collecting(observer, KEYS.all_alive, liveliness=True) as changes:
        timer = threading.Timer(0.2, os.kill, (os.getpid(), signum))
        timer.start()
        try:
            driver.run()  # on the main thread: installs the handlers
        finally:
            timer.cancel()
        wait_until(lambda: changes and changes[-1].kind == zenoh.SampleKind.DELETE, "the token to go")
    assert driver.shutdowns == 1
    assert signal.getsignal(signum) is previous
    driver.close()  # idempotent
    assert driver.shutdowns == 1
    with pytest.raises(RuntimeError, match="closed"):
        driver.run()


FROZEN_NODE = """
import sys
from htmpc_stack.node import Node, NodeConfig
from htmpc_stack.zconfig import peer_config
session = peer_config([sys.argv[1]], lease_ms=int(sys.argv[2]), scouting_delay_ms=0)
Node(NodeConfig(name="frozen", rate_hz=10.0, session=session)).run()
"""


def test_a_frozen_node_loses_its_token_after_the_lease(router: str, observer: zenoh.Session) -> None:
    """A stopped (SIGSTOP) process cannot close its links: its token goes when its lease runs out."""
    with collecting(observer, KEYS.alive("frozen"), liveliness=True) as changes:
        process = subprocess.Popen([sys.executable, "-c", FROZEN_NODE, router, str(LEASE_MS)])
        try:
            wait_until(lambda: changes, "the token", timeout_s=10.0)
            os.kill(process.pid, signal.SIGSTOP)
            frozen_at = time.monotonic()
            wait_until(lambda: changes[-1].kind == zenoh.SampleKind.DELETE, "the lease to expire")
            assert 0.5 * LEASE_MS <= 1e3 * (time.monotonic() - frozen_at) <= 3 * LEASE_MS
            os.kill(process.pid, signal.SIGCONT)
            process.terminate()  # SIGTERM: the node stops its loop and closes
            assert process.wait(timeout=5.0) == 0
        finally:
            process.kill()
            process.wait()


# --- publisher ids (issue item 7: a key with two publishers is reported) -------------------------------------
def test_latest_reports_two_alternating_publishers_but_not_a_replaced_one(caplog, monkeypatch) -> None:
    import logging

    from htmpc_stack import node as node_module
    from htmpc_stack.node import ANONYMOUS_PUBLISHER, PUBLISHER_FORGET_S, Latest

    now = [100.0]
    monkeypatch.setattr(node_module.time, "monotonic", lambda: now[0])
    inbox = Latest(KEYS.plan_tasks, BasePose, logging.getLogger("test.latest"))
    pose = BasePose(stamp_ns=1, seq=0, x=0.0, y=0.0, yaw=0.0).encode()

    def arrive(publisher: str | None, dt_s: float = 0.05) -> None:
        now[0] += dt_s
        inbox.on_sample(FakeSample(KEYS.plan_tasks, pose, publisher))  # type: ignore[arg-type]

    for _ in range(5):
        arrive("planner-1")
    arrive("planner-2")  # a new id that takes over (a restarted planner): not a second publisher
    arrive("planner-2")
    assert inbox.publisher_switches == 0 and set(inbox.publishers()) == {"planner-1", "planner-2"}
    now[0] += PUBLISHER_FORGET_S + 0.1  # planner-1 is gone for good
    arrive("planner-2")
    assert inbox.publishers() == ("planner-2",)
    # A second publisher (a plain put, no id) interleaving with the planner: every switch back counts.
    for _ in range(10):
        arrive(None)
        arrive("planner-2")
    assert inbox.publisher_switches == 19  # the first anonymous sample is a takeover; each one after a switch
    assert set(inbox.publishers()) == {ANONYMOUS_PUBLISHER, "planner-2"}
    reports = [r for r in caplog.records if "publishers on" in r.getMessage()]
    assert len(reports) == 1  # 1 s of switches: one line
    assert KEYS.plan_tasks in reports[0].getMessage() and "planner-2" in reports[0].getMessage()
    assert inbox.received == 28 and inbox.get() is not None  # the messages themselves are still delivered


def test_each_publisher_attaches_its_id_and_a_node_counts_a_second_one(router: str, observer: zenoh.Session) -> None:
    source = Node(node_config(router, "source"))
    sink = Node(node_config(router, "sink"))
    try:
        first = source.publisher(KEYS.state_base_pose, BasePose)
        second = source.publisher(KEYS.state_base_pose, BasePose)
        assert first.id != second.id and first.id.startswith(str(source._session.zid()))
        inbox = sink.subscribe(KEYS.state_base_pose, BasePose)
        wait_until(lambda: inbox.received, "link", retry=lambda: first.publish(x=0.0, y=0.0, yaw=0.0))
        for _ in range(5):
            first.publish(x=0.0, y=0.0, yaw=0.0)
            time.sleep(0.01)
        assert sink.publisher_switches == 0 and inbox.publishers() == (first.id,)
        for _ in range(5):
            second.publish(x=1.0, y=0.0, yaw=0.0)
            time.sleep(0.01)
            first.publish(x=0.0, y=0.0, yaw=0.0)
            time.sleep(0.01)
        wait_until(lambda: sink.publisher_switches >= 5, "the switches to be counted")
        assert set(inbox.publishers()) == {first.id, second.id}
    finally:
        sink.close()
        source.close()
