"""Two sources on one key, and payloads above their key's cap, as the bus layer sees them (issue 21, Security).

Logic on given times (:class:`PublisherTracker`); :class:`Latest` fed fake samples on a patched clock. Before
issue 21 a copied publisher id hid a second source (the ids were compared, never the sequence numbers) and a
5 MB valid payload was decoded on Zenoh's thread (stalling every callback of the node).
"""

from __future__ import annotations

import logging

import pytest
from helpers import FakeSample

from htmpc_stack import pubsub as pubsub_module
from htmpc_stack.keys import SMALL_PAYLOAD_BYTES, WINDOW_PAYLOAD_BYTES, Keys, payload_cap, single_source
from htmpc_stack.messages import ArmJointState, BaseTwistCommand, MessageError, TaskWindow
from htmpc_stack.node import Latest, Publisher
from htmpc_stack.runtime.publishers import (
    CONFLICT_MEMORY_S,
    REGRESSION_WINDOW_S,
    SOURCE_OVERLAP_S,
    PublisherTracker,
)

KEYS = Keys("mm1")
KEY = KEYS.cmd_base_twist
PERIOD_S = 0.01  # the controller's 100 Hz


def test_one_publisher_in_order_is_never_a_conflict() -> None:
    tracker = PublisherTracker()
    for k in range(500):
        assert tracker.observe(KEY, "ctrl", k, k * PERIOD_S).evidence is None
    assert tracker.conflict(5.0) is None and tracker.evidence == 0


def test_a_second_id_beside_the_live_one_is_a_conflict_at_its_first_message() -> None:
    tracker = PublisherTracker()
    t = 0.0
    for k in range(10):
        t += PERIOD_S
        tracker.observe(KEY, "ctrl", k, t)
    seen = tracker.observe(KEY, "intruder", 0, t + 0.001)  # the intruder's very first message
    assert seen.evidence is not None and "ctrl" in seen.evidence and "intruder" in seen.evidence
    assert tracker.conflict(t + 0.002) == seen.evidence
    # While both go on the evidence keeps coming; once the intruder stops it ages out.
    for k in range(10, 20):
        t += PERIOD_S
        tracker.observe(KEY, "ctrl", k, t)
    assert tracker.conflict(t) is not None
    t += SOURCE_OVERLAP_S + 0.01
    for k in range(20, 20 + round(CONFLICT_MEMORY_S / PERIOD_S) + 2):
        t += PERIOD_S
        assert tracker.observe(KEY, "ctrl", k, t).evidence is None
    assert tracker.conflict(t) is None


def test_a_restarted_publisher_replaces_the_old_one() -> None:
    """A node restarted by the supervisor publishes again after more than SOURCE_OVERLAP_S, with a new id."""
    tracker = PublisherTracker()
    for k in range(10):
        tracker.observe(KEY, "ctrl-1", k, k * PERIOD_S)
    t = 9 * PERIOD_S + SOURCE_OVERLAP_S + 0.5  # the restart's back-off and start-up
    for k in range(10):
        assert tracker.observe(KEY, "ctrl-2", k, t + k * PERIOD_S).evidence is None
    assert tracker.conflict(t + 1.0) is None


def test_two_streams_under_a_copied_id_are_a_conflict_by_their_sequence_numbers() -> None:
    """The intruder copies the controller's id: the ids agree, the interleaved seq numbers go back."""
    tracker = PublisherTracker()
    t = 0.0
    for k in range(100):
        t += PERIOD_S
        tracker.observe(KEY, "ctrl", k, t)
    evidence = []
    for j in range(5):  # the intruder's own count, interleaved at the same rate
        t += PERIOD_S / 2
        evidence.append(tracker.observe(KEY, "ctrl", j, t).evidence)
        t += PERIOD_S / 2
        evidence.append(tracker.observe(KEY, "ctrl", 100 + j, t).evidence)
    assert evidence[0] is None  # one regression alone is not enough (a sample delivered twice, a re-route)
    assert any(e is not None and "seq went back" in e for e in evidence[:4])
    assert tracker.conflict(t) is not None
    # An intruder ahead of the controller: each controller message is then the one that goes back.
    tracker = PublisherTracker()
    for k in range(10):
        tracker.observe(KEY, "ctrl", k, k * PERIOD_S)
    t = 10 * PERIOD_S
    for j in range(3):
        tracker.observe(KEY, "ctrl", 10**9 + j, t)
        tracker.observe(KEY, "ctrl", 10 + j, t + PERIOD_S / 2)
        t += PERIOD_S
    assert tracker.conflict(t) is not None


def test_a_tool_that_starts_a_new_stream_after_the_last_is_not_two_sources() -> None:
    """An anonymous tool (no id) restarting its count at 0 once, or after a pause, is one source at a time."""
    tracker = PublisherTracker()
    t = 0.0
    for burst in range(3):
        for k in range(50):
            t += 0.02
            assert tracker.observe(KEY, "anonymous", k, t).evidence is None, (burst, k)
        t += 0.02  # the next stream starts right away: one regression per stream
    assert tracker.conflict(t) is None
    assert REGRESSION_WINDOW_S < 50 * 0.02


def test_the_old_switch_count_is_kept() -> None:
    tracker = PublisherTracker()
    t = 0.0
    for k in range(5):
        t += 0.05
        tracker.observe(KEY, "a", k, t)
        t += 0.05
        tracker.observe(KEY, "b", k, t)
    assert tracker.switches == 8  # b's first message is a takeover, every later change a switch back
    assert set(tracker.publishers(KEY, t)) == {"a", "b"}


# --- Latest: the evidence reaches the Input; payloads above the cap are never decoded -----------------------------
@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    now = [100.0]
    monkeypatch.setattr(pubsub_module.time, "monotonic", lambda: now[0])
    return now


def twist(seq: int) -> bytes:
    return BaseTwistCommand(stamp_ns=1, seq=seq, vx=0.1, vy=0.0, wz=0.0).encode()


def test_the_input_carries_the_evidence_of_a_copied_id(clock: list[float]) -> None:
    inbox = Latest(KEY, BaseTwistCommand, logging.getLogger("test.sources"))
    for k in range(20):
        clock[0] += PERIOD_S
        inbox.on_sample(FakeSample(KEY, twist(k), "ctrl-1"))  # type: ignore[arg-type]
    assert inbox.snapshot().conflict is None
    for j in range(3):
        clock[0] += PERIOD_S / 2
        inbox.on_sample(FakeSample(KEY, twist(j), "ctrl-1"))  # type: ignore[arg-type]
        clock[0] += PERIOD_S / 2
        inbox.on_sample(FakeSample(KEY, twist(20 + j), "ctrl-1"))  # type: ignore[arg-type]
    snapshot = inbox.snapshot()
    assert snapshot.conflict is not None and "ctrl-1" in snapshot.conflict
    assert inbox.source_conflicts >= 1 and inbox.conflict() == snapshot.conflict


def test_a_payload_above_its_keys_cap_is_dropped_and_counted_before_decoding(
        clock: list[float], monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    """A 5 MB *valid* payload (a state message padded with JSON whitespace) decoded fine before: under the
    decoder's 8 MiB bound."""
    decoded: list[int] = []
    real_decode = pubsub_module.decode

    def counting_decode(payload, expected):  # type: ignore[no-untyped-def]
        decoded.append(len(payload))
        return real_decode(payload, expected)

    monkeypatch.setattr(pubsub_module, "decode", counting_decode)
    key = KEYS.state_arm_joints
    state = ArmJointState(stamp_ns=1, seq=0, q=(0.0,) * 6, qd=(0.0,) * 6).encode()
    padded = state[:-1] + b" " * 5_000_000 + b"}"
    assert real_decode(padded, ArmJointState) is not None  # valid JSON, a valid message
    inbox = Latest(key, ArmJointState, logging.getLogger("test.sources"))
    for _ in range(3):
        inbox.on_sample(FakeSample(key, padded, "intruder"))  # type: ignore[arg-type]
    assert decoded == [] and inbox.received == 0
    assert inbox.oversized == 3 and inbox.rejected == 3
    assert "exceeds the cap" in caplog.text
    inbox.on_sample(FakeSample(key, state, "ur10"))  # type: ignore[arg-type]
    assert inbox.received == 1 and decoded == [len(state)]


def test_caps_are_per_key_and_the_window_gets_more() -> None:
    assert payload_cap(KEYS.cmd_arm_joint_velocity) == SMALL_PAYLOAD_BYTES
    assert payload_cap(KEYS.state_base_pose) == SMALL_PAYLOAD_BYTES
    assert payload_cap(KEYS.mocap_body("person_1")) == SMALL_PAYLOAD_BYTES
    assert payload_cap(KEYS.plan_tasks) == WINDOW_PAYLOAD_BYTES > 100 * SMALL_PAYLOAD_BYTES


def test_a_publisher_refuses_a_payload_above_its_keys_cap() -> None:
    class Session:
        def zid(self) -> str:
            return "z"

        def declare_publisher(self, key, **_):  # type: ignore[no-untyped-def]
            class P:
                def put(self, *_a, **_k) -> None:
                    raise AssertionError("sent")
            return P()

    from htmpc_stack.messages import Task, TaskReference

    publisher = Publisher(Session(), KEYS.plan_tasks, TaskWindow, lambda: 1, express=False)  # type: ignore[arg-type]
    n = 20_000
    reference = TaskReference(start_ns=0, t_s=tuple(0.1 * i for i in range(n)),
                              points=tuple((1.0 + i / n, -2.0 - i / n, 0.5 + i / n) for i in range(n)))
    tasks = tuple(Task(id=f"long_{i}", kind="ee", reference=reference, tolerance_m=0.1, hold_s=0.0) for i in range(8))
    with pytest.raises(MessageError, match="exceeds the cap"):  # a valid window of 8 x 20 000 samples
        publisher.publish(l_o=0, tasks=tasks)


def test_an_intruder_repeating_the_publishers_current_seq_is_caught_but_a_re_sent_message_is_not() -> None:
    tracker = PublisherTracker()
    t = 0.0
    for k in range(10):
        t += PERIOD_S
        tracker.observe(KEY, "ctrl", k, t, fingerprint=hash(("ctrl", k)))
        t += PERIOD_S / 2  # the intruder right after each controller message, with the same seq, its own content
        tracker.observe(KEY, "ctrl", k, t, fingerprint=hash(("intruder", k)))
    assert tracker.conflict(t) is not None
    resent = PublisherTracker()  # a tool re-sending one message until it is heard: a duplicate, one source
    for j in range(20):
        assert resent.observe(KEY, "anonymous", 0, j * 0.05, fingerprint=hash("the message")).evidence is None


def test_two_operators_at_once_on_the_operators_keys_are_not_a_second_source(clock: list[float]) -> None:
    """Two ``htmpc-stack plan resume`` a moment apart are two sessions, each with its own id, on plan/command;
    before, the drivers read that as an intruder and held. The same on a command key is one."""
    from htmpc_stack.messages import PlanCommand  # noqa: PLC0415

    assert not single_source(KEYS.plan_command) and not single_source(KEYS.plan_instruction)
    assert single_source(KEY) and single_source(KEYS.state_base_pose)
    operators = Latest(KEYS.plan_command, PlanCommand, logging.getLogger("test.sources"))
    twists = Latest(KEY, BaseTwistCommand, logging.getLogger("test.sources"))
    for k in range(6):
        clock[0] += PERIOD_S
        command = PlanCommand(stamp_ns=1, seq=0, command="resume").encode()
        operators.on_sample(FakeSample(KEYS.plan_command, command, f"operator-{k % 2}"))  # type: ignore[arg-type]
        twists.on_sample(FakeSample(KEY, twist(k), f"ctrl-{k % 2}"))  # type: ignore[arg-type]
    assert operators.received == 6 and operators.conflict() is None and operators.source_conflicts == 0
    assert twists.conflict() is not None and twists.source_conflicts >= 1
