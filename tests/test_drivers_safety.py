"""The drivers' library without Zenoh: limits, limiter (clip, rate limit, NaN), watchdog, registry, config, the
decimation of readings by their stamps, and the drivers' logic (real-time ticks, lockstep stamps) on given times."""

import logging
import math

import numpy as np
import pytest

from drivers.decimator import StampDecimator
from drivers.errors import DriverError
from drivers.limiter import VelocityLimiter
from drivers.logic import DriverLogic
from drivers.ridgeback.config import RidgebackConfig
from drivers.ridgeback.limits import RIDGEBACK_LIMITS
from drivers.ur10.config import UR10Config
from drivers.ur10.limits import UR10_LIMITS, UR10_POSITION_BOUNDS
from drivers.watchdog import CommandWatchdog
from htmpc.params import ARM, BASE, RobotLimits
from htmpc_stack.messages import ArmJointVelocityCommand
from htmpc_stack.registry import BackendRegistry
from htmpc_stack.runtime import Input
from mm_description.limits import AxisLimits
from stackbase.errors import ConfigError, StackError

LIMITS = AxisLimits(names=("a", "b"), max_velocity=(1.0, 2.0), max_acceleration=(4.0, 2.0))
DT = 0.01


def test_driver_limits_come_from_the_robot_bounds() -> None:
    bounds = RobotLimits()
    assert UR10_LIMITS.max_velocity == tuple(bounds.v_max[ARM])
    assert UR10_LIMITS.max_acceleration == tuple(bounds.a_max[ARM])
    assert RIDGEBACK_LIMITS.max_velocity == tuple(bounds.v_max[BASE])  # the Ridgeback's 1.1 m/s, 2 rad/s
    assert RIDGEBACK_LIMITS.max_acceleration[:2] == (2.5, 2.5)
    assert RIDGEBACK_LIMITS.max_acceleration[2] == pytest.approx(2.5 / 0.5945)


@pytest.mark.parametrize(
    ("velocity", "acceleration"), [((1.0,), (1.0, 1.0)), ((1.0, 0.0), (1.0, 1.0)), ((1.0, math.nan), (1.0, 1.0))]
)
def test_limits_reject_wrong_lengths_and_non_positive_values(velocity: tuple, acceleration: tuple) -> None:
    with pytest.raises(ConfigError, match="AxisLimits.max_velocity"):
        AxisLimits(names=("a", "b"), max_velocity=velocity, max_acceleration=acceleration)


def test_command_within_limits_is_reached_within_the_acceleration_bound() -> None:
    limiter = VelocityLimiter(LIMITS)
    outputs = [limiter.limit([0.5, -1.0], DT) for _ in range(60)]
    assert np.allclose(outputs[-1], [0.5, -1.0])
    steps = np.diff(np.vstack([np.zeros(2), *outputs]), axis=0)
    assert np.all(np.abs(steps) <= np.array(LIMITS.max_acceleration) * DT + 1e-12)
    # Straight line in velocity space: both axes arrive together (b, the slower axis, sets the pace).
    arrival = [int(np.argmax(np.isclose(np.vstack(outputs)[:, i], target))) for i, target in enumerate([0.5, -1.0])]
    assert arrival[0] == arrival[1] == math.ceil(1.0 / (2.0 * DT)) - 1
    assert limiter.acceleration_violations == arrival[0] and limiter.velocity_violations == 0


def test_command_beyond_the_velocity_bound_is_scaled_keeping_its_direction(caplog: pytest.LogCaptureFixture) -> None:
    limiter = VelocityLimiter(LIMITS)
    with caplog.at_level(logging.WARNING, logger="drivers.limiter"):
        for _ in range(200):
            output = limiter.limit([3.0, 3.0], DT)  # a at 3x its bound, b at 1.5x
    assert np.allclose(output, [1.0, 1.0])  # scaled by 1/3: direction kept, a at its bound
    assert limiter.velocity_violations == 200
    assert caplog.text.count("velocity limit of a, b") == 2  # 2 s of driver time: one line per second


def test_decelerate_ramps_to_rest_within_limits_then_holds_zero() -> None:
    limiter = VelocityLimiter(RIDGEBACK_LIMITS)
    cruise = np.array([1.0, -0.5, 1.5])
    for _ in range(100):
        limiter.limit(cruise, DT)
    assert np.allclose(limiter.output, cruise)
    violations = limiter.acceleration_violations
    profile = [limiter.decelerate(DT) for _ in range(80)]
    steps = np.abs(np.diff(np.vstack([cruise, *profile]), axis=0))
    assert np.all(steps <= np.array(RIDGEBACK_LIMITS.max_acceleration) * DT + 1e-12)
    speeds = np.linalg.norm(np.vstack(profile), axis=1)
    assert np.all(np.diff(speeds) <= 0)  # monotone
    stop_tick = int(np.argmax(speeds == 0.0))
    assert stop_tick == math.ceil(RIDGEBACK_LIMITS.stop_time_s(cruise) / DT) - 1  # as fast as the limits allow
    assert limiter.at_rest() and not np.any(profile[-1])
    assert limiter.acceleration_violations == violations  # deliberate deceleration is no violation


@pytest.mark.parametrize(
    "command", [[math.nan, 0.0], [0.0, math.inf], [0.0], [0.0, 0.0, 0.0], [[0.0, 0.0]], ["x", 0.0], None]
)
def test_malformed_command_is_rejected_and_the_output_kept(command: object) -> None:
    limiter = VelocityLimiter(LIMITS)
    limiter.limit([0.02, 0.01], DT)
    with pytest.raises(DriverError, match="command"):
        limiter.limit(command, DT)  # type: ignore[arg-type]
    assert np.allclose(limiter.output, [0.02, 0.01])


@pytest.mark.parametrize("dt_s", [0.0, -0.01, math.nan, math.inf])
def test_bad_time_step_is_rejected(dt_s: float) -> None:
    limiter = VelocityLimiter(LIMITS)
    with pytest.raises(DriverError, match="dt_s"):
        limiter.limit([0.0, 0.0], dt_s)
    with pytest.raises(DriverError, match="dt_s"):
        limiter.decelerate(dt_s)


def test_watchdog_trips_on_fresh_to_stale_only(caplog: pytest.LogCaptureFixture) -> None:
    watchdog = CommandWatchdog(0.2, what="test command")
    with caplog.at_level(logging.INFO, logger="drivers.watchdog"):
        assert not watchdog.fresh(math.inf)  # waiting for a first command: stale, not a trip
        assert watchdog.trips == 0
        assert watchdog.fresh(0.0) and watchdog.fresh(0.2)
        assert not watchdog.fresh(0.21) and not watchdog.fresh(5.0)
        assert watchdog.trips == 1
        assert watchdog.fresh(0.01)
        assert not watchdog.fresh(0.3)
    assert watchdog.trips == 2
    assert caplog.text.count("no fresh test command") == 2


@pytest.mark.parametrize("timeout_s", [0.0, -1.0, math.nan, math.inf])
def test_watchdog_needs_a_positive_timeout(timeout_s: float) -> None:
    with pytest.raises(DriverError, match="timeout"):
        CommandWatchdog(timeout_s)


def test_registry_lists_the_known_backends_and_imports_lazily() -> None:
    registry = BackendRegistry("test backend", {"sim": "drivers.ur10.sim_backend:SimArmBackend", "b": "x.y:Z"})
    assert registry.names == ("b", "sim")
    assert registry.load("sim").__name__ == "SimArmBackend"
    with pytest.raises(ConfigError, match="unknown test backend 'rtde'; known: b, sim"):
        registry.check("rtde")
    with pytest.raises(ModuleNotFoundError):
        registry.load("b")  # registered, imported only when chosen
    with pytest.raises(ConfigError, match="expected 'package.module:ClassName'"):
        BackendRegistry("test backend", {"bad": "no_colon"})


def test_driver_configs_need_only_the_backend() -> None:
    ur10, base = UR10Config(name="ur10", backend="sim"), RidgebackConfig(name="ridgeback", backend="sim")
    assert (ur10.rate_hz, ur10.watchdog_s, ur10.lockstep) == (125.0, 0.2, False)
    assert (base.rate_hz, base.watchdog_s, base.lockstep) == (50.0, 0.2, False)
    with pytest.raises(TypeError, match="backend"):
        UR10Config(name="ur10")  # type: ignore[call-arg]
    with pytest.raises(ConfigError, match="unknown Ridgeback backend 'ethercat'; known: can, sim"):
        RidgebackConfig(name="ridgeback", backend="ethercat")
    with pytest.raises(ConfigError, match=r"^watchdog_s 0.001: expected a finite number >= 0.008 \[s\]$"):
        UR10Config(name="ur10", backend="sim", watchdog_s=0.001)  # less than one period
    for bad in ({"watchdog_s": "0.2"}, {"watchdog_s": math.inf}, {"lockstep": "false"}, {"rate_hz": True}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            RidgebackConfig(name="ridgeback", backend="sim", **bad)


def test_driver_errors_are_stack_errors_and_value_errors() -> None:
    assert issubclass(DriverError, StackError) and issubclass(DriverError, ValueError)
    assert not issubclass(DriverError, ConfigError)  # a bad command is not a configuration error


MS = 1_000_000  # [ns]


def picked(decimator: StampDecimator, stamps: list[int]) -> list[int]:
    return [stamp for stamp in stamps if decimator.pick(stamp)]


@pytest.mark.parametrize(("period_ms", "every"), [(8, 2), (20, 5), (4, 1)])
def test_decimator_keeps_every_nth_reading_of_a_faster_stream(period_ms: int, every: int) -> None:
    plant = [1_000 * MS + 4 * MS * k for k in range(200)]  # 250 Hz
    assert picked(StampDecimator(period_ms * MS), plant) == plant[::every]


def test_decimator_choice_does_not_drift_with_late_readings() -> None:
    """Late readings (positive jitter below half the input interval) change no choice; the phase is kept."""
    rng = np.random.default_rng(1)
    nominal = [4 * MS * k for k in range(500)]
    late = [stamp + int(rng.uniform(0.0, 1.9 * MS)) for stamp in nominal]
    late[0] = nominal[0]  # the slots start on time
    assert picked(StampDecimator(20 * MS), late) == late[::5]
    assert picked(StampDecimator(8 * MS), late) == late[::2]


def test_decimator_fills_each_slot_after_a_stall_and_keeps_the_mean_rate() -> None:
    """The plant stalls for 17 ms (one late sample), then resumes on its grid: no slot stays empty for long."""
    stamps = [stamp * MS for stamp in (0, 4, 8, 12, 16, 33, 36, 40, 44, 48, 52, 56, 60)]
    assert picked(StampDecimator(8 * MS), stamps) == [stamp * MS for stamp in (0, 8, 16, 33, 40, 48, 56)]


def test_decimator_restarts_when_the_clock_goes_back_and_ignores_repeats() -> None:
    decimator = StampDecimator(8 * MS)
    assert picked(decimator, [s * MS for s in (100, 104, 108, 108, 108, 112, 116)]) == [100 * MS, 108 * MS, 116 * MS]
    assert picked(decimator, [s * MS for s in (3, 7, 11, 15, 19)]) == [3 * MS, 11 * MS, 19 * MS]  # a restart at 3 ms


def test_decimator_passes_a_slower_stream_whole() -> None:
    stamps = [10 * MS * k for k in range(100)]  # 100 Hz into a 125 Hz driver
    assert picked(StampDecimator(8 * MS), stamps) == stamps


def test_decimator_needs_a_positive_period() -> None:
    with pytest.raises(DriverError, match="period"):
        StampDecimator(0)


# --- the driver logic, deterministic (times passed in, no bus) -------------------------------------
MS = 1_000_000  # [ns]


def arm_logic(start_s: float = 0.0) -> DriverLogic[ArmJointVelocityCommand]:
    return DriverLogic(UR10_LIMITS, rate_hz=125.0, watchdog_s=0.2, what="arm commands",
                       command_velocity=lambda c: np.asarray(c.qd), backend="sim", start_s=start_s)


def arm_command(qd0: float, stamp_ns: int = 0, source_stamp_ns: int = 0) -> ArmJointVelocityCommand:
    return ArmJointVelocityCommand(stamp_ns=stamp_ns, seq=0, qd=(qd0, 0.0, 0.0, 0.0, 0.0, 0.0),
                                   source_stamp_ns=source_stamp_ns)


def test_logic_limits_fresh_commands_over_the_tick_step_and_decelerates_when_stale() -> None:
    logic = arm_logic()
    a_max, period = UR10_LIMITS.max_acceleration[0], 1.0 / 125.0
    command = arm_command(1.0, source_stamp_ns=7)
    sent = logic.tick(Input(command, age_s=0.0, received=1), now_s=period)
    assert sent.velocity[0] == pytest.approx(a_max * period) and sent.source_stamp_ns == 7 and sent.stamp_ns is None
    # A late tick: the step is measured, capped at two periods.
    sent = logic.tick(Input(command, age_s=0.05, received=1), now_s=period + 1.0)
    assert sent.velocity[0] == pytest.approx(a_max * 3 * period)
    # Older than the watchdog: decelerate (a trip), no provenance.
    before = sent.velocity[0]
    sent = logic.tick(Input(command, age_s=0.25, received=1), now_s=period + 1.0 + period)
    assert sent.velocity[0] == pytest.approx(before - a_max * period) and sent.source_stamp_ns == 0
    assert logic.watchdog.trips == 1
    # No command at all: at rest, and it stays there.
    assert not np.any(arm_logic().tick(Input(), now_s=period).velocity)


def test_logic_held_while_the_backend_does_not_execute_resumes_from_rest_within_the_bound() -> None:
    logic = arm_logic()
    a_max, period = UR10_LIMITS.max_acceleration[0], 1.0 / 125.0
    command = arm_command(1.0)
    t = 0.0
    for _ in range(100):  # at speed
        t += period
        sent = logic.tick(Input(command, age_s=0.0, received=1), now_s=t)
    assert sent.velocity[0] == pytest.approx(1.0)
    # The hardware faulted and stopped on its own: the limiter is held at rest while the controller keeps asking.
    for _ in range(10):
        t += period
        assert not np.any(logic.hold(t).velocity)
    # Commanding again: from rest, one acceleration step per tick, never the 1 rad/s it had before the fault.
    t += period
    sent = logic.tick(Input(command, age_s=0.0, received=1), now_s=t)
    assert sent.velocity[0] == pytest.approx(a_max * period)


def test_logic_stop_ramp_reaches_rest_within_the_limits_then_zero() -> None:
    logic = arm_logic()
    for k in range(1, 80):
        logic.tick(Input(arm_command(1.0), age_s=0.0, received=1), now_s=k / 125.0)
    assert logic.limiter.output[0] == pytest.approx(1.0)
    *ramp, zero = logic.stop_ramp()
    qd0 = np.array([1.0] + [send.velocity[0] for send in ramp])
    assert len(ramp) >= 2 and qd0[-1] == 0.0 and not np.any(zero.velocity)
    assert np.all(np.diff(qd0) < 0) and np.max(-np.diff(qd0)) <= UR10_LIMITS.max_acceleration[0] / 125.0 * 1.0001


def test_logic_lockstep_limits_over_the_stamp_step_and_stops_at_the_newest_stamp() -> None:
    logic = arm_logic()
    a_max, period = UR10_LIMITS.max_acceleration[0], 1.0 / 125.0
    start = 5_000 * MS
    first = logic.forward(arm_command(0.0, start, 11))
    assert first is not None and (first.stamp_ns, first.source_stamp_ns) == (start, 11)
    step = logic.forward(arm_command(1.0, start + 10 * MS, 22))  # 10 ms of simulated time
    assert step is not None and step.velocity[0] == pytest.approx(a_max * 0.010, rel=1e-9)
    gap_command = arm_command(1.0, start + 1010 * MS, 33)
    gap = logic.forward(gap_command)  # 1 s later: capped at two periods
    assert gap is not None and gap.velocity[0] == pytest.approx(a_max * (0.010 + 2 * period), rel=1e-9)
    assert logic.forward(gap_command) is None  # the same command again is not forwarded twice
    back = logic.forward(arm_command(1.0, start, 44))  # the stamp went back: no time to accelerate in
    assert back is not None and back.stamp_ns == start and back.velocity[0] == gap.velocity[0]
    logic.reading(start + 2000 * MS, now_s=0.0, every=True)
    stop = logic.zero_once()  # the newest simulated time seen: the reading's
    assert stop.stamp_ns == start + 2000 * MS and not np.any(stop.velocity)


def test_logic_picks_readings_by_their_stamps_and_reports_a_silent_backend() -> None:
    logic = arm_logic(start_s=0.0)
    stamps = [10_000 * MS + 4 * MS * k for k in range(20)]  # 250 Hz plant
    picked = [s for k, s in enumerate(stamps) if logic.reading(s, now_s=0.001 * k)]
    assert picked == stamps[::2]  # 125 Hz: every 2nd
    assert all(logic.reading(s, now_s=0.1, every=True) for s in (1, 1, 2))  # lockstep: every one, repeats too
    logic.check_silence(now_s=0.1 + 0.9)
    assert not logic.degraded()
    logic.check_silence(now_s=0.1 + 1.01)
    assert logic.degraded()
    logic.reading(3, now_s=1.2)
    assert not logic.degraded()
    logic.reading_rejected(ValueError("implausible"))
    assert logic.rejected_readings == 1


# --- command stamps (issue item 7) and joint position limits (item 8), on given times ----------------------
NOW_NS = 1_700_000_000 * 1_000_000_000  # the stack clock of these tests [ns]
STAMP_1970_NS = 1_000_000_000  # 1 s after the epoch [ns]
STAMP_2255_NS = (2255 - 1970) * 31_557_600 * 1_000_000_000  # [ns]


def test_logic_refuses_commands_stamped_far_from_the_stack_clock_and_ramps_to_zero(caplog) -> None:
    logic = arm_logic()
    period, a_max = 1.0 / 125.0, UR10_LIMITS.max_acceleration[0]
    assert logic.stamps.max_age_ns == 500 * MS  # the default bound, each way
    t = 0.0
    for stamp in (STAMP_1970_NS, STAMP_2255_NS, NOW_NS - 501 * MS, NOW_NS + 501 * MS):
        for _ in range(3):  # the same command at three ticks: refused each time, counted once
            t += period
            sent = logic.tick(Input(arm_command(1.0, stamp), age_s=0.0, received=1), now_s=t, now_ns=NOW_NS)
            assert not np.any(sent.velocity) and sent.source_stamp_ns == 0
    assert logic.rejected_commands == 4
    assert "stamped" in caplog.text and "not executed" in caplog.text
    # Within the bound both ways: executed.
    for stamp in (NOW_NS - 400 * MS, NOW_NS + 400 * MS):
        t += period
        sent = logic.tick(Input(arm_command(1.0, stamp), age_s=0.0, received=1), now_s=t, now_ns=NOW_NS)
        assert sent.velocity[0] > 0.0
    # A bad stamp while moving: decelerated within the limits, as for a missing command.
    moving = sent.velocity[0]
    t += period
    sent = logic.tick(Input(arm_command(1.0, STAMP_2255_NS), age_s=0.0, received=1), now_s=t, now_ns=NOW_NS)
    assert sent.velocity[0] == pytest.approx(moving - a_max * period)
    assert logic.rejected_commands == 5


def test_logic_lockstep_refuses_commands_stamped_far_from_the_newest_plant_state() -> None:
    logic = arm_logic()
    start = 5_000 * MS
    assert logic.forward(arm_command(0.5, STAMP_2255_NS)) is not None  # no plant state seen yet: nothing to compare
    logic = arm_logic()
    logic.reading(start, now_s=0.0, every=True)
    assert logic.forward(arm_command(0.5, STAMP_2255_NS)) is None
    assert logic.forward(arm_command(0.5, start - 600 * MS)) is None
    assert logic.rejected_commands == 2
    sent = logic.forward(arm_command(0.5, start + 10 * MS))  # the next instant: forwarded
    assert sent is not None and sent.stamp_ns == start + 10 * MS and sent.velocity[0] > 0.0


def test_the_command_stamp_bound_is_a_driver_setting() -> None:
    assert UR10Config(name="ur10", backend="sim").max_command_age_s == 0.5
    assert RidgebackConfig(name="ridgeback", backend="sim", max_command_age_s=2.0).max_command_age_s == 2.0
    for bad in (0.0, -1.0, math.inf, "0.5", True):
        with pytest.raises(ConfigError, match="max_command_age_s"):
            UR10Config(name="ur10", backend="sim", max_command_age_s=bad)  # type: ignore[arg-type]


def guarded_arm_logic() -> DriverLogic[ArmJointVelocityCommand]:
    return DriverLogic(UR10_LIMITS, rate_hz=125.0, watchdog_s=0.2, what="arm commands",
                       command_velocity=lambda c: np.asarray(c.qd), backend="sim", start_s=0.0,
                       position_bounds=UR10_POSITION_BOUNDS)


def test_the_driver_position_bounds_are_the_controllers_planning_box() -> None:
    limits = RobotLimits()
    assert UR10_POSITION_BOUNDS.lower == tuple(limits.q_lower[ARM]) and UR10_POSITION_BOUNDS.upper == tuple(
        limits.q_upper[ARM])
    assert UR10_POSITION_BOUNDS.lower[0] == 0.0  # the shoulder pan plans in [0, pi]


def test_logic_brakes_a_joint_driven_toward_its_bound_within_the_acceleration_bound() -> None:
    """A constant command toward the shoulder pan's lower bound (0 rad): the joint stops before it; every step
    of the output stays within the acceleration bound; the other joints keep their command."""
    logic = guarded_arm_logic()
    period, a_max = 1.0 / 125.0, np.asarray(UR10_LIMITS.max_acceleration)
    q = np.array([0.8, -0.8, 1.5, -0.8, 1.5, 1.3])
    previous = np.zeros(6)
    command = ArmJointVelocityCommand(stamp_ns=0, seq=0, qd=(-2.0, 0.3, 0.0, 0.0, 0.0, 0.0), source_stamp_ns=0)
    lowest = q[0]
    for k in range(1, 400):
        logic.reading(k, now_s=k * period, every=True, positions=q)  # the reading: one period old at the tick
        sent = logic.tick(Input(command, age_s=0.0, received=1), now_s=k * period)
        assert np.all(np.abs(sent.velocity - previous) <= a_max * period * (1 + 1e-9))
        q = q + sent.velocity * period
        previous = sent.velocity
        lowest = min(lowest, q[0])
    assert -0.01 < lowest and abs(q[0]) < 0.01 and abs(previous[0]) < 1e-6  # stopped at the bound
    assert previous[1] == pytest.approx(0.3)  # joint 2 was far from its bounds: it moves as commanded
    assert logic.positions is not None and logic.positions.clips >= 1


def test_logic_stops_motion_further_out_and_allows_motion_back_in() -> None:
    logic = guarded_arm_logic()
    period, a_max = 1.0 / 125.0, UR10_LIMITS.max_acceleration[0]
    outside = (-0.3, -0.8, 1.5, -0.8, 1.5, 1.3)  # the shoulder pan 0.3 rad below its bound
    logic.reading(1, now_s=0.0, every=True, positions=outside)
    sent = logic.tick(Input(arm_command(-1.0), age_s=0.0, received=1), now_s=period)
    assert not np.any(sent.velocity)  # further out: nothing
    sent = logic.tick(Input(arm_command(1.0), age_s=0.0, received=1), now_s=2 * period)
    assert sent.velocity[0] == pytest.approx(a_max * period)  # back in: as commanded, within the limits
    # Already moving outward when the joint is found beyond the bound: decelerated, not stopped in one step.
    logic = guarded_arm_logic()
    logic.reading(1, now_s=0.0, every=True, positions=(1.5, -0.8, 1.5, -0.8, 1.5, 1.3))
    for k in range(1, 200):
        sent = logic.tick(Input(arm_command(-1.0), age_s=0.0, received=1), now_s=k * period)
    assert sent.velocity[0] == pytest.approx(-1.0)
    logic.reading(2, now_s=0.0, every=True, positions=outside)
    sent = logic.tick(Input(arm_command(-1.0), age_s=0.0, received=1), now_s=200 * period)
    assert sent.velocity[0] == pytest.approx(-1.0 + a_max * period)
    # In lockstep the same.
    logic = guarded_arm_logic()
    logic.reading(5_000 * MS, now_s=0.0, every=True, positions=outside)
    out = logic.forward(arm_command(-1.0, 5_000 * MS))
    assert out is not None and not np.any(out.velocity)


def test_logic_without_positions_or_bounds_clips_nothing() -> None:
    logic = guarded_arm_logic()  # no reading yet: nothing known, nothing clipped
    assert logic.tick(Input(arm_command(1.0), age_s=0.0, received=1), now_s=0.008).velocity[0] > 0.0
    plain = arm_logic()
    plain.reading(1, now_s=0.0, every=True, positions=(-5.0,) * 6)  # no bounds: positions ignored
    assert plain.positions is None
    assert plain.tick(Input(arm_command(-1.0), age_s=0.0, received=1), now_s=0.008).velocity[0] < 0.0


# --- the operator's hold (issue 21): a second source, or a lost stream with after_command_loss: hold -------------
RESUME_CONFLICT = "2 ids publish cmd/arm/joint_velocity at once (ctrl, intruder); a key of the stack has one publisher"


def _speed_up(logic: DriverLogic[ArmJointVelocityCommand], t: float, qd0: float = 1.0, ticks: int = 100) -> float:
    period = 1.0 / 125.0
    for _ in range(ticks):
        t += period
        logic.tick(Input(arm_command(qd0), age_s=0.0, received=1), now_s=t)
    return t


def test_logic_a_second_source_holds_the_driver_and_never_hands_it_the_robot(caplog) -> None:
    """Before issue 21 the driver kept executing the newest command whoever sent it: the intruder drove."""
    logic = arm_logic()
    a_max, period = UR10_LIMITS.max_acceleration[0], 1.0 / 125.0
    t = _speed_up(logic, 0.0)
    assert logic.limiter.output[0] == pytest.approx(1.0) and logic.holding is None
    intruder = arm_command(2.0)  # the newest command is the intruder's, and the bus layer saw two sources
    outputs = []
    for _ in range(200):
        t += period
        outputs.append(logic.tick(Input(intruder, age_s=0.0, received=1, conflict=RESUME_CONFLICT), now_s=t).velocity)
    speeds = np.array([o[0] for o in outputs])
    assert np.all(np.diff(np.concatenate(([1.0], speeds))) <= 1e-12)  # never toward the intruder's 2 rad/s
    assert np.all(np.abs(np.diff(np.concatenate(([1.0], speeds)))) <= a_max * period + 1e-12)  # within the limits
    assert speeds[-1] == 0.0 and logic.holding is not None and "second source" in logic.holding
    detail = logic.operator_hold.detail
    assert detail is not None and detail.startswith("holding the robot:") and "plan resume" in detail
    # A resume while the second source is live: refused, said, still held.
    t += period
    assert logic.tick(Input(intruder, age_s=0.0, received=1, conflict=RESUME_CONFLICT), now_s=t, resumes=1) \
        .velocity[0] == 0.0
    assert logic.holding is not None and "resume was refused" in (logic.operator_hold.detail or "")
    # The intruder gone (no evidence any more), the controller's commands alone: still held until a resume.
    for _ in range(50):
        t += period
        assert logic.tick(Input(arm_command(1.0), age_s=0.0, received=1), now_s=t, resumes=1).velocity[0] == 0.0
    t += period
    sent = logic.tick(Input(arm_command(1.0), age_s=0.0, received=1), now_s=t, resumes=2)
    assert logic.holding is None and sent.velocity[0] == pytest.approx(a_max * period)  # from rest, within bounds
    assert "resumed by the operator" in caplog.text and "resume refused" in caplog.text


def test_logic_a_resume_with_no_command_stream_keeps_the_hold() -> None:
    logic = arm_logic()
    t = _speed_up(logic, 0.0)
    t += 1.0 / 125.0
    logic.tick(Input(arm_command(1.0), age_s=0.0, received=1, conflict=RESUME_CONFLICT), now_s=t)
    t += 5.0
    logic.tick(Input(arm_command(1.0), age_s=5.0, received=1), now_s=t, resumes=1)  # everything silent
    assert logic.holding is not None and "no fresh" in (logic.operator_hold.detail or "")


@pytest.mark.parametrize("after_command_loss", ["resume", "hold"])
def test_logic_after_command_loss_decides_whether_a_returning_stream_moves_the_robot(after_command_loss: str) -> None:
    logic = DriverLogic(UR10_LIMITS, rate_hz=125.0, watchdog_s=0.2, what="arm commands",
                        command_velocity=lambda c: np.asarray(c.qd), backend="sim", start_s=0.0,
                        after_command_loss=after_command_loss)
    period = 1.0 / 125.0
    t = _speed_up(logic, 0.0, qd0=0.5)
    command = arm_command(0.5)
    for k in range(1, 100):  # the link is cut: the last command ages past the watchdog
        t += period
        logic.tick(Input(command, age_s=k * period, received=1), now_s=t)
    assert logic.limiter.at_rest()
    for _ in range(100):  # the link is back: the controller's stream is fresh again
        t += period
        logic.tick(Input(command, age_s=0.0, received=1), now_s=t)
    if after_command_loss == "resume":
        assert logic.holding is None and logic.limiter.output[0] == pytest.approx(0.5)
        return
    assert logic.holding is not None and "stream stopped" in logic.holding and logic.limiter.at_rest()
    t += period
    logic.tick(Input(command, age_s=0.0, received=1), now_s=t, resumes=1)
    assert logic.holding is None
    assert logic.limiter.output[0] == pytest.approx(UR10_LIMITS.max_acceleration[0] * period)


def test_logic_no_stream_yet_is_not_a_lost_stream() -> None:
    logic = DriverLogic(UR10_LIMITS, rate_hz=125.0, watchdog_s=0.2, what="arm commands",
                        command_velocity=lambda c: np.asarray(c.qd), backend="sim", start_s=0.0,
                        after_command_loss="hold")
    for k in range(1, 200):
        logic.tick(Input(), now_s=k / 125.0)
    assert logic.holding is None


def test_logic_lockstep_holds_on_a_second_source_too() -> None:
    logic = arm_logic()
    sent = None
    for k in range(50):
        sent = logic.forward(arm_command(1.0, stamp_ns=(k + 1) * 8 * MS))
    assert sent is not None and sent.velocity[0] > 0.0
    outputs = []
    for k in range(50, 200):
        out = logic.forward(arm_command(2.0, stamp_ns=(k + 1) * 8 * MS), conflict=RESUME_CONFLICT)
        assert out is not None and out.stamp_ns == (k + 1) * 8 * MS  # the plant still gets its stamped command
        outputs.append(out.velocity[0])
    assert np.all(np.diff(outputs) <= 1e-12) and outputs[-1] == 0.0 and logic.holding is not None


def test_after_command_loss_is_a_checked_driver_setting() -> None:
    assert UR10Config(name="ur10", backend="sim").after_command_loss == "resume"
    assert RidgebackConfig(name="ridgeback", backend="sim", after_command_loss="hold").after_command_loss == "hold"
    with pytest.raises(ConfigError, match="after_command_loss 'stop': expected one of 'resume', 'hold'"):
        UR10Config(name="ur10", backend="sim", after_command_loss="stop")
