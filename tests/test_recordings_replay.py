"""Replay (recordings/replay.py, ``htmpc-stack replay``): order, count, timing scaled by the speed (on an
injected clock), span, topics, loops, lockstep barriers, errors; and over Zenoh on loopback."""

from __future__ import annotations

import threading

import pytest
from helpers import wait_until
from recording_files import KEYS, T0, arm, arm_command, mission_recording, pose, write_recording

from htmpc_stack.messages import PlantStepRequest
from recordings.replay import (
    REPLAY_PUBLISHER_ID,
    ReplayOptions,
    ReplayStalledError,
    StepGate,
    message_instant,
    plan_replay,
    run_replay,
    step_barriers,
)
from recordings.source import RecordingUnreadableError, iter_recorded, read_summary
from stack_cli.main import main

MS = 1_000_000


class FakeClock:
    """A clock that only moves when slept on."""

    def __init__(self) -> None:
        self.now = 100.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds


def _replay(path, options, gate=None):
    clock = FakeClock()
    sent: list[tuple[str, int, float]] = []
    plan = plan_replay(path, options)
    result = run_replay(plan, options, lambda m: sent.append((m.topic, m.log_time_ns, clock.now)), gate=gate,
                        clock=clock, sleep=clock.sleep)
    return plan, result, sent


def test_every_message_in_order_with_spacing_scaled_by_speed(tmp_path):
    path = mission_recording(tmp_path / "r.mcap", n=10)
    recorded = [(m.topic, m.log_time_ns) for m in iter_recorded(path)]
    for speed in (1.0, 4.0):
        _, result, sent = _replay(path, ReplayOptions(speed=speed))
        assert [(t, lt) for t, lt, _ in sent] == recorded  # every message, in order; no /foxglove/ channel
        assert result.published == len(recorded) and result.loops == 1
        for (_, lt0, w0), (_, lt1, w1) in zip(sent, sent[1:], strict=False):
            assert w1 - w0 == pytest.approx((lt1 - lt0) / 1e9 / speed, abs=1e-9)


def test_as_fast_as_possible_never_sleeps(tmp_path):
    path = mission_recording(tmp_path / "r.mcap", n=5)
    clock = FakeClock()
    options = ReplayOptions(speed=None)
    run_replay(plan_replay(path, options), options, lambda m: None, clock=clock, sleep=clock.sleep)
    assert clock.sleeps == []


def test_start_end_topics_and_loop(tmp_path):
    path = mission_recording(tmp_path / "r.mcap", n=20)  # instants every 10 ms from T0
    _, _, sent = _replay(path, ReplayOptions(start_s=0.05, end_s=0.1, topics=("state/arm/joints",)))
    assert [t for t, _, _ in sent] == [KEYS.state_arm_joints] * 5
    assert [lt for _, lt, _ in sent] == [T0 + i * 10 * MS + 1000 for i in range(5, 10)]
    _, result, looped = _replay(path, ReplayOptions(topics=(KEYS.cmd_base_twist,), loops=3))
    assert result.loops == 3 and len(looped) == 60
    # Each pass starts over: the recording's order, three times.
    assert [lt for _, lt, _ in looped] == [lt for _, lt, _ in looped[:20]] * 3


def test_only_replays_the_given_prefixes(tmp_path):
    path = mission_recording(tmp_path / "r.mcap", n=5)
    plan, _, sent = _replay(path, ReplayOptions(only=("state/",)))
    assert set(plan.topics) == {KEYS.state_arm_joints, KEYS.state_base_pose} and not plan.lockstep
    assert {t for t, _, _ in sent} == set(plan.topics)


def test_clear_errors(tmp_path):
    missing = tmp_path / "none.mcap"
    with pytest.raises(RecordingUnreadableError, match="no such recording"):
        plan_replay(missing, ReplayOptions())
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(b"this is not an mcap file at all")
    with pytest.raises(RecordingUnreadableError, match="not a readable recording"):
        plan_replay(broken, ReplayOptions())
    path = mission_recording(tmp_path / "r.mcap", n=3)
    with pytest.raises(RecordingUnreadableError, match=f"unknown topic {KEYS.root}/state/nothing"):
        plan_replay(path, ReplayOptions(topics=("state/nothing",)))
    with pytest.raises(RecordingUnreadableError, match="no keys under plant/"):
        plan_replay(path, ReplayOptions(only=("plant/",)))
    with pytest.raises(RecordingUnreadableError, match="no keys of robot 'mm2'"):
        plan_replay(path, ReplayOptions(robot="mm2"))


def test_a_truncated_recording_replays_what_it_holds(tmp_path):
    path = mission_recording(tmp_path / "r.mcap", n=30)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 3])  # no summary, the last chunk cut off
    summary = read_summary(cut)
    assert KEYS.state_arm_joints in summary.channels
    assert 0 < len(list(iter_recorded(cut))) < len(list(iter_recorded(path)))


def test_cli_errors_exit_non_zero(tmp_path, capsys):
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(b"\x89MCAP0\r\n garbage")
    assert main(["replay", str(broken), "--router", "tcp/127.0.0.1:1"]) == 2
    assert "not a readable recording" in capsys.readouterr().err
    assert main(["replay", str(tmp_path / "missing.mcap")]) == 2
    assert "no such recording" in capsys.readouterr().err
    path = mission_recording(tmp_path / "r.mcap", n=3)
    assert main(["replay", str(path), "--topics", "cmd/nothing"]) == 2
    assert "unknown topic" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["replay", str(path), "--speed", "0"])


# -- lockstep ------------------------------------------------------------------------------------------
def _lockstep_recording(path, instants=5):
    """A lockstep run as recorded: per instant the state (arm, pose), then the controller's command and its
    step request; the plant's next state follows the request."""
    entries = []
    log = T0
    for i in range(instants):
        t = i * 10 * MS
        for message, key in ((arm(t, i), KEYS.state_arm_joints), (pose(t, i), KEYS.state_base_pose),
                             (arm_command(t, i), KEYS.cmd_arm_joint_velocity),
                             (PlantStepRequest(stamp_ns=t, seq=i, duration_ns=10 * MS, commands_stamp_ns=t),
                              KEYS.plant_step_request)):
            log += MS
            entries.append((key, message, log))
    return write_recording(path, entries)


def test_lockstep_barriers_wait_for_the_previous_instant(tmp_path):
    path = _lockstep_recording(tmp_path / "l.mcap")
    plan = plan_replay(path, ReplayOptions(only=("state/",)))
    assert plan.lockstep and [s for _, s in plan.step_log] == [0, 10 * MS, 20 * MS, 30 * MS, 40 * MS]
    barriers = [(message_instant(m.data), b) for m, b in step_barriers(plan, iter_recorded(path, plan.topics))]
    # The state of instant 0 goes at once; that of t waits for the live step request of t - 10 ms.
    assert barriers == [(0, None), (0, None)] + [(t, t - 10 * MS) for i in range(1, 5) for t in (i * 10 * MS,) * 2]


def test_a_state_recorded_late_never_waits_for_its_own_instant(tmp_path):
    """Log order says the state of t came after the step request of t (a late recorder), stamps say it
    belongs to t: the barrier is the earlier of the two, t - 10 ms, or the replay would deadlock."""
    entries = [(KEYS.state_arm_joints, arm(0, 0), T0), (KEYS.plant_step_request,
               PlantStepRequest(stamp_ns=0, seq=0, duration_ns=10 * MS, commands_stamp_ns=0), T0 + 1),
               (KEYS.plant_step_request, PlantStepRequest(stamp_ns=10 * MS, seq=1, duration_ns=10 * MS,
                                                          commands_stamp_ns=10 * MS), T0 + 2),
               (KEYS.state_arm_joints, arm(10 * MS, 1), T0 + 3)]
    path = write_recording(tmp_path / "late.mcap", entries)
    plan = plan_replay(path, ReplayOptions(only=("state/",)))
    assert [b for _, b in step_barriers(plan, iter_recorded(path, plan.topics))] == [None, 0]


def test_lockstep_replay_follows_the_live_step_requests(tmp_path):
    path = _lockstep_recording(tmp_path / "l.mcap")
    options = ReplayOptions(only=("state/",), speed=None, lockstep_wait_s=30.0)
    plan = plan_replay(path, options)
    gate = StepGate()
    sent: list[int] = []
    ahead: list[int] = []

    def live_controller(message):  # answers each instant once both of its state messages are in
        instant = message_instant(message.data)
        if instant > 0 and not gate.reached(instant - 10 * MS):
            ahead.append(instant)  # the replay ran ahead of the live controller
        sent.append(instant)
        if sent.count(sent[-1]) == 2:
            t = sent[-1]
            threading.Thread(target=gate.on_request, args=(PlantStepRequest(
                stamp_ns=t, seq=0, duration_ns=10 * MS, commands_stamp_ns=t),)).start()

    result = run_replay(plan, options, live_controller, gate=gate)
    assert sent == [i * 10 * MS for i in range(5) for _ in range(2)] and ahead == []
    assert result.published == 10


def test_lockstep_replay_reports_a_stall(tmp_path):
    path = _lockstep_recording(tmp_path / "l.mcap")
    options = ReplayOptions(only=("state/",), speed=None, lockstep_wait_s=0.2)
    with pytest.raises(ReplayStalledError, match="did not request the plant step of t = 0.000 s"):
        run_replay(plan_replay(path, options), options, lambda m: None, gate=StepGate())
    with pytest.raises(ValueError, match="cannot loop"):
        plan_replay(path, ReplayOptions(only=("state/",), loops=2))


# -- over the bus ---------------------------------------------------------------------------------------
def test_replay_publishes_on_the_bus_as_its_own_publisher(tmp_path, router, observer):
    path = mission_recording(tmp_path / "r.mcap", n=10)
    expected = [(m.topic, m.data) for m in iter_recorded(path) if m.topic != KEYS.status("ur10")]
    received: list[tuple[str, bytes, str]] = []
    sub = observer.declare_subscriber(f"{KEYS.root}/**", lambda s: received.append(
        (str(s.key_expr), s.payload.to_bytes(), s.attachment.to_bytes().decode())))
    try:
        topics = ",".join(sorted({t for t, _ in expected}))
        status = main(["replay", str(path), "--router", router, "--speed", "20", "--topics", topics])
        assert status == 0
        wait_until(lambda: len(received) >= len(expected), "every replayed message", timeout_s=30)
    finally:
        sub.undeclare()
    assert [(t, d) for t, d, _ in received] == expected
    assert {a for _, _, a in received} == {REPLAY_PUBLISHER_ID}


def test_replay_feeds_the_live_view_too(tmp_path, router, observer, capsys):
    path = mission_recording(tmp_path / "r.mcap", n=3)
    received: list[str] = []
    sub = observer.declare_subscriber(KEYS.state_arm_joints, lambda s: received.append(str(s.key_expr)))
    try:
        status = main(["replay", str(path), "--router", router, "--speed", "max", "--topics", "state/arm/joints",
                       "--live-view", "--live-view-port", "0"])
        err = capsys.readouterr().err
        assert status == 0, err
        assert "live view on ws://127.0.0.1:" in err and "replayed 3 messages" in err
        wait_until(lambda: len(received) == 3, "the replayed messages", timeout_s=30)
    finally:
        sub.undeclare()
