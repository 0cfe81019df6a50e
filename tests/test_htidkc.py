"""HTIDKC baseline: Jacobians, the lexicographic cascade, closed-loop behaviour, bounds, bad input, fallbacks."""

from __future__ import annotations

import numpy as np
import pytest

from htmpc.errors import ConfigError, InputError, SolverError
from htmpc.htidkc import CONSTRAINT_LEVEL, HTIDKC, HTIDKCConfig, constraint_rows, reference_rate
from htmpc.htidkc_sim import default_sim_config, simulate_htidkc
from htmpc.model import CollisionModel
from htmpc.params import NQ, Q_HOME
from htmpc.references import ConstantReference, square_wave, straight_line
from htmpc.sim import TABLE_I_PEAK, SimConfig, home_state, square_wave_tasks
from htmpc.tasks import BasePositionTask, EEPositionTask

FD_STEP = 1e-6


@pytest.fixture(scope="module")
def controller() -> HTIDKC:
    return HTIDKC()


@pytest.fixture(scope="module")
def square_wave_run(controller):
    """The Table I square-wave case, 16 s at 50 Hz."""
    controller.reset()
    return simulate_htidkc(controller, square_wave_tasks(controller, TABLE_I_PEAK), home_state(controller))


def _central_difference(fn, q: np.ndarray) -> np.ndarray:
    cols = []
    for i in range(NQ):
        dq = np.zeros(NQ)
        dq[i] = FD_STEP
        cols.append((fn(q + dq) - fn(q - dq)) / (2 * FD_STEP))
    return np.stack(cols, axis=1)


def _state(q: np.ndarray, v: np.ndarray | None = None) -> np.ndarray:
    return np.concatenate([q, np.zeros(NQ) if v is None else v])


# --- Jacobians -----------------------------------------------------------------------------------------
def test_base_point_and_jacobian_are_the_base_coordinates(controller, rng):
    q = Q_HOME + rng.normal(0.0, 0.3, NQ)
    sample = controller.kinematics.evaluate(q)
    np.testing.assert_array_equal(sample.points["base"], q[0:2])
    np.testing.assert_array_equal(sample.jacobians["base"], np.hstack([np.eye(2), np.zeros((2, NQ - 2))]))
    np.testing.assert_allclose(_central_difference(lambda qq: qq[0:2], q), sample.jacobians["base"], atol=1e-9)


def test_kinematics_jacobians_match_finite_differences(controller, rng):
    q = Q_HOME + rng.normal(0.0, 0.3, NQ)
    sample = controller.kinematics.evaluate(q)
    np.testing.assert_allclose(sample.points["ee"], controller.robot.ee_position(q), atol=1e-12)
    fd_ee = _central_difference(lambda qq: controller.kinematics.evaluate(qq).points["ee"], q)
    np.testing.assert_allclose(sample.jacobians["ee"], fd_ee, atol=1e-7)
    np.testing.assert_allclose(sample.jacobians["ee"], controller.robot.frame_jacobian(q, "ee"), atol=1e-10)
    assert sample.distances.shape == (len(CollisionModel().pairs),)
    fd_d = _central_difference(lambda qq: controller.kinematics.evaluate(qq).distances, q)
    np.testing.assert_allclose(sample.distance_jacobian, fd_d, atol=1e-7)


def test_reference_rate_is_the_slope_and_zero_for_steps():
    line = straight_line(np.zeros(2), np.array([3.0, 4.0]), speed=0.5, start_time=1.0)
    np.testing.assert_allclose(reference_rate(line, 2.0), [0.3, 0.4], atol=1e-12)
    np.testing.assert_allclose(reference_rate(line, 20.0), [0.0, 0.0], atol=1e-12)
    wave = square_wave(np.ones(2), np.zeros(2), switch_time=8.0)
    np.testing.assert_array_equal(reference_rate(wave, 8.0), [0.0, 0.0])


def test_constraint_rows_are_the_documented_bounds(controller):
    cfg = controller.config
    lim = cfg.limits
    q, qdot_prev = Q_HOME.copy(), np.linspace(-0.5, 0.5, NQ)
    sample = controller.kinematics.evaluate(q)
    rows = constraint_rows(q, qdot_prev, sample, cfg, controller.kinematics.distance_jacobian_mask)
    gain = cfg.bound_gain / cfg.dt
    np.testing.assert_allclose(rows.bound[:NQ], gain * (lim.q_upper - q))
    np.testing.assert_allclose(rows.bound[NQ:2 * NQ], gain * (q - lim.q_lower))
    np.testing.assert_allclose(rows.bound[4 * NQ:5 * NQ], lim.a_max * cfg.dt + qdot_prev)
    np.testing.assert_allclose(rows.bound[6 * NQ:], cfg.collision_gain / cfg.dt * (sample.distances - 0.05))
    np.testing.assert_allclose(rows.matrix[6 * NQ:], -sample.distance_jacobian)
    assert not np.any(rows.matrix[~rows.mask])  # the QP pattern covers every nonzero


# --- The cascade -----------------------------------------------------------------------------------------
def test_lower_level_keeps_the_optimum_of_the_levels_above(controller):
    """A far EE target cannot be met in one period (acceleration bounds): its optimal slack must survive."""
    ee_home = controller.robot.ee_position(Q_HOME)
    ee = EEPositionTask(ConstantReference(ee_home + np.array([0.4, -0.3, 0.2])), name="ee")
    base = BasePositionTask(ConstantReference(np.array([-1.0, 1.0])), name="base")
    x = _state(Q_HOME, np.full(NQ, 0.02))

    controller.reset()
    alone = controller.step(0.0, x, [ee]).status
    controller.reset()
    both = controller.step(0.0, x, [ee, base]).status

    assert alone.fallback is None and both.fallback is None
    ee_slack = alone.levels[1].slack_norm
    assert ee_slack > 1e-2  # the EE level is genuinely in conflict with the bounds
    assert both.levels[1].slack_norm == pytest.approx(ee_slack, abs=1e-6)
    assert both.levels[1].residual_norm == pytest.approx(ee_slack, abs=1e-6)  # kept by the final command
    assert both.levels[2].slack_norm > 1e-2  # the base task is left with what remains
    assert both.levels[0].name == CONSTRAINT_LEVEL
    assert both.levels[0].residual_norm <= both.levels[0].slack_norm + 1e-7


def test_infeasible_constraint_level_keeps_its_minimal_violation(controller):
    """Moving fast toward a position bound: bound and acceleration rows conflict; the tasks may not widen it."""
    q = Q_HOME.copy()
    q[3] = 0.02  # shoulder pan 0.02 rad above its lower bound 0
    v = np.zeros(NQ)
    v[3] = -1.0  # ... moving toward it at 1 rad/s: braking to -0.02 rad/s needs more than a_max dt
    ee = EEPositionTask(ConstantReference(controller.robot.ee_position(q)), name="ee")
    controller.reset()
    status = controller.step(0.0, _state(q, v), [ee]).status
    constraint = status.levels[0]
    assert constraint.slack_norm > 0.5
    assert constraint.residual_norm == pytest.approx(constraint.slack_norm, abs=1e-6)


# --- Closed loop ---------------------------------------------------------------------------------------
def test_reachable_base_target_with_ee_hold_converges(controller):
    ee_home = controller.robot.ee_position(Q_HOME)
    tasks = [EEPositionTask(ConstantReference(ee_home), name="ee"),
             BasePositionTask(ConstantReference(np.array([0.4, -0.3])), name="base")]
    controller.reset()
    res = simulate_htidkc(controller, tasks, home_state(controller), default_sim_config(controller, 20.0))
    assert res.errors[:, 0].max() < 5e-3
    assert res.errors[-1, 0] < 1e-3
    assert res.errors[-1, 1] < 5e-3
    assert sum(f is not None for f in res.fallbacks) == 0


def test_square_wave_table_one_case_holds_ee_while_base_approaches_peak(square_wave_run):
    res = square_wave_run
    part1 = res.t < 8.0
    ee, base = res.errors[:, 0], res.errors[:, 1]
    assert ee.max() < 0.015
    assert base[part1][-1] < 0.3 * base[0]  # most of the way to the unreachable peak
    assert np.all(np.diff(base[part1][::50]) < 0)  # steadily closer
    assert base[-1] < 0.5 * base[~part1][0]  # part 2 heads back home
    assert sum(f is not None for f in res.fallbacks) == 0


def test_commands_respect_velocity_and_acceleration_bounds(controller, square_wave_run):
    lim, dt = controller.config.limits, controller.config.dt
    v = square_wave_run.x[:, NQ:]  # the commands, as the velocity plant follows them exactly
    assert np.all(np.abs(v) <= lim.v_max + 1e-7)
    assert np.all(np.abs(np.diff(v, axis=0)) <= lim.a_max * dt + 1e-7)
    assert np.max(np.abs(np.diff(v, axis=0)) / (lim.a_max * dt)) > 0.9  # the bound is active, not idle


def test_median_step_time_is_a_few_milliseconds(square_wave_run):
    assert np.median(square_wave_run.solve_time[:, 3]) < 5e-3


def test_sim_rejects_a_control_period_other_than_the_controller_dt(controller):
    tasks = square_wave_tasks(controller)
    with pytest.raises(ConfigError, match="control_period"):
        simulate_htidkc(controller, tasks, home_state(controller), SimConfig(duration=1.0, control_period=0.1))


# --- Bad input and failures --------------------------------------------------------------------------
def test_bad_input_raises_input_error(controller):
    tasks = square_wave_tasks(controller)
    x = home_state(controller)
    bad = x.copy()
    bad[4] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        controller.step(0.0, bad, tasks)
    with pytest.raises(InputError, match="shape"):
        controller.step(0.0, x[:NQ], tasks)
    with pytest.raises(InputError, match="empty"):
        controller.step(0.0, x, [])
    with pytest.raises(InputError, match="finite"):
        controller.step(float("nan"), x, tasks)


def test_bad_config_raises_config_error():
    with pytest.raises(ConfigError, match="dt"):
        HTIDKCConfig(dt=0.0)
    with pytest.raises(ConfigError, match="regularisation"):
        HTIDKCConfig(regularisation=-1.0)


def test_qp_failure_gives_a_finite_braking_or_upper_level_command(controller, monkeypatch):
    tasks = square_wave_tasks(controller)
    v = np.linspace(-0.4, 0.4, NQ)
    x = _state(Q_HOME, v)
    lim, dt = controller.config.limits, controller.config.dt
    solve_task = controller.cascade.solve_task

    def fail_base(task, above, rows, slack):
        if task.name == "base":
            raise SolverError("injected", status="injected")
        return solve_task(task, above, rows, slack)

    monkeypatch.setattr(controller.cascade, "solve_task", fail_base)
    controller.reset()
    step = controller.step(0.0, x, tasks)
    assert step.status.fallback == "level_failed"
    assert not step.status.levels[2].ok
    np.testing.assert_allclose(step.command, controller.last_levels[-1].qdot)

    def fail_all(*_args):
        raise SolverError("injected", status="injected")

    monkeypatch.setattr(controller.cascade, "solve_constraints", fail_all)
    controller.reset()
    step = controller.step(0.0, x, tasks)
    assert step.status.fallback == "stop"
    assert np.all(np.isfinite(step.command))
    assert np.all(np.abs(step.command - v) <= lim.a_max * dt + 1e-12)
    assert np.all(np.abs(step.command) < np.abs(v) + 1e-12)  # braking
