"""HTMPC behaviour: optimality of the SQP, the hierarchy, bounds, collision, and bad input."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from htmpc.config import HTMPCConfig
from htmpc.controller import HTMPC
from htmpc.errors import ConfigError, InputError, SolverError
from htmpc.model import CollisionModel, Kinematics
from htmpc.params import NQ, Q_HOME, RobotLimits, SoftConstraintParams
from htmpc.qp import QPSolver
from htmpc.references import ConstantReference, Reference
from htmpc.sim import SimConfig, home_state, simulate, square_wave_tasks
from htmpc.stmpc import horizon_sqrt_weights
from htmpc.tasks import BasePositionTask, EEPositionTask

EE_HOME = np.array([1.48962656, 0.173941, 0.70547214])


def _ipopt_solve(problem, x0, p, z0):
    """Solve the level's NLP (same objective, dynamics as equality constraints) with IPOPT."""
    a_eq = ca.DM(problem.a_eq)
    nlp = {"x": problem.z, "p": problem.p, "f": problem.merit_expr, "g": ca.mtimes(a_eq, problem.z)}
    solver = ca.nlpsol("ipopt_check", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": 0,
                                                       "ipopt.tol": 1e-12, "ipopt.acceptable_tol": 1e-12})
    rhs = np.concatenate([x0, np.zeros(problem.a_eq.shape[0] - x0.size)])
    sol = solver(x0=z0, p=p, lbg=rhs, ubg=rhs)
    assert solver.stats()["success"], solver.stats()["return_status"]
    return np.array(sol["x"]).ravel(), float(sol["f"])


def test_single_task_sqp_converges_to_ipopt_optimum():
    controller = HTMPC(HTMPCConfig(max_iter=40))
    x0 = np.concatenate([Q_HOME, np.zeros(NQ)])
    target = EE_HOME + np.array([0.15, 0.1, -0.1])
    task = EEPositionTask(ConstantReference(target))
    controller.step(0.0, x0, [task])
    sqp = controller.last_levels[0]
    assert sqp.steps[:3] == [1.0] * 3  # full Gauss-Newton steps far from the solution

    problem = controller.level_problem(["ee"])
    n = controller.config.horizon
    weights = horizon_sqrt_weights(task.stage_weight, task.terminal_weight, n)
    controller.reset()  # parameters of the first step: no previous input
    p = controller.level_parameters(problem, [np.tile(target, n + 1)], [weights], [])
    z_ipopt, f_ipopt = _ipopt_solve(problem, x0, p, controller.warm_start(x0, 0.0) * 0 + sqp.z)
    # Start IPOPT from the cold warm start too: both must land on the same local optimum.
    z_cold, f_cold = _ipopt_solve(problem, x0, p, controller.warm_start(x0, 0.0))
    assert f_cold == pytest.approx(f_ipopt, rel=1e-7)
    assert sqp.merit == pytest.approx(f_ipopt, rel=1e-6)
    np.testing.assert_allclose(sqp.z, z_cold, atol=1e-4)


def test_hierarchy_keeps_ee_while_base_goes_to_workspace_limit():
    """EE hold above a base peak out of reach: EE stays within a few delta, base gets as close as it can."""
    delta = 1e-3
    ht = HTMPC(HTMPCConfig(lex_tolerance=delta))
    res = simulate(ht, square_wave_tasks(ht), home_state(ht), SimConfig(duration=8.0))
    ee, base = res.errors[:, 0], res.errors[:, 1]
    assert ee.max() < 10 * delta + 5e-3  # closed-loop bound consistent with a per-step tolerance of 1 mm
    assert base[-1] < 0.5 * base[0]  # base moved most of the way toward the unreachable peak
    # ... and stops where the arm reaches its limit: the EE-to-shoulder distance is near full reach.
    shoulder = ht.robot.frame_position(res.x[-1, :NQ], "upper_arm_link")
    reach = np.linalg.norm(ht.robot.ee_position(res.x[-1, :NQ]) - shoulder)
    assert reach > 1.2

    ws = HTMPC(HTMPCConfig(weighted_sum=True))
    res_ws = simulate(ws, square_wave_tasks(ws), home_state(ws), SimConfig(duration=8.0))
    assert res_ws.errors[:, 0].max() > 0.1  # the weighted sum visibly gives up the EE task
    assert res_ws.errors[:, 0].max() > 5 * ee.max()


def test_reachable_secondary_target_both_errors_converge(htmpc_default):
    ht = HTMPC(HTMPCConfig(lex_tolerance=1e-3))
    ee_home = ht.robot.ee_position(Q_HOME)
    tasks = [EEPositionTask(ConstantReference(ee_home)), BasePositionTask(ConstantReference([0.4, -0.3]))]
    res = simulate(ht, tasks, home_state(ht), SimConfig(duration=10.0))
    assert res.errors[-1, 1] < 0.01
    assert res.errors[-1, 0] < 0.005
    assert res.errors[:, 0].max() < 0.02


def test_bounds_hold_in_closed_loop():
    limits = RobotLimits().with_base_speed(0.5)
    ht = HTMPC(HTMPCConfig(limits=limits))
    res = simulate(ht, square_wave_tasks(ht, peak=np.array([-1.5, 1.2])), home_state(ht))
    q, v = res.x[:, :NQ], res.x[:, NQ:]
    assert np.all(np.abs(v) <= limits.v_max + 1e-3)
    assert np.all(q >= limits.q_lower - 1e-3) and np.all(q <= limits.q_upper + 1e-3)
    dv = np.diff(v, axis=0) / 0.1  # mean accelerations over each control period
    assert np.all(np.abs(dv) <= limits.a_max + 1e-3)


def _min_self_distance(controller, states):
    kin = Kinematics(controller.robot)
    col = CollisionModel()
    fn = kin.function("sd", col.distances(kin))
    return min(float(np.min(np.array(fn(x[:NQ])))) for x in states)


def test_self_collision_avoided_only_when_enabled():
    # Base held at the origin (level 1), EE asked to a point low in front of the base (level 2):
    # reaching it would push the gripped object into the base.
    tasks = [BasePositionTask(ConstantReference([0.0, 0.0])), EEPositionTask(ConstantReference([0.6, 0.0, 0.3]))]
    results = {}
    for enabled in (False, True):
        ht = HTMPC(HTMPCConfig(soft=SoftConstraintParams(self_collision=enabled)))
        res = simulate(ht, tasks, home_state(ht), SimConfig(duration=6.0))
        results[enabled] = (_min_self_distance(ht, res.x), res.errors[-1, 1])
    assert results[False][0] < -0.1  # the scenario collides without the constraint
    assert results[False][1] < 0.01  # ... because the EE reaches its target
    assert results[True][0] > 0.0  # with it, no overlap (the relaxed barrier may enter the 5 cm margin)
    assert results[True][1] > 0.1  # and the EE stops short of the target


# ---- bad input ---------------------------------------------------------------------------------

def test_nan_state_is_rejected(htmpc_default):
    x = np.concatenate([Q_HOME, np.zeros(NQ)])
    x[4] = np.nan
    task = EEPositionTask(ConstantReference(EE_HOME))
    with pytest.raises(InputError, match="non-finite"):
        htmpc_default.step(0.0, x, [task])
    with pytest.raises(InputError, match="shape"):
        htmpc_default.step(0.0, x[:10], [task])


def test_implausible_positions_are_rejected(htmpc_default):
    x = np.concatenate([Q_HOME, np.zeros(NQ)])
    task = EEPositionTask(ConstantReference(EE_HOME))
    for index, value in ((0, 150.0), (4, 20.0)):  # beyond the message bounds: 100 m, 4 pi rad
        bad = x.copy()
        bad[index] = value
        with pytest.raises(InputError, match="implausible"):
            htmpc_default.step(0.0, bad, [task])


def test_a_joint_past_its_bound_is_planned_back_inside():
    """Item 8: a state with the shoulder pan 0.3 rad below its bound (0 rad) and the wrist 0.2 rad above pi
    is planned from (the relaxed barriers are defined there); following the plans brings both back inside
    within a few control steps, and every step is a fresh solve (no fallback)."""
    controller = HTMPC()
    limits = controller.config.limits
    q = Q_HOME.copy()
    q[3], q[8] = -0.3, np.pi + 0.2
    x = np.concatenate([q, np.zeros(NQ)])
    task = EEPositionTask(ConstantReference(controller.robot.ee_position(Q_HOME)))
    t, inside_at = 0.0, None
    for k in range(10):
        result = controller.step(t, x, [task])
        assert result.status.fallback is None, result.status.message
        if k == 1:  # the plan moves them toward the range
            v = result.plan.velocity_command(t + 0.05, limits)
            assert v[3] > 0.0 and v[8] < 0.0, v
        x, t = result.plan.states[1].copy(), t + controller.config.dt  # the robot follows the plan
        if inside_at is None and limits.q_lower[3] <= x[3] and x[8] <= limits.q_upper[8]:
            inside_at = k
    assert inside_at is not None and inside_at <= 8, x[:NQ]


def test_wrong_reference_is_rejected(htmpc_default):
    with pytest.raises(ConfigError, match="dim"):
        EEPositionTask(ConstantReference([1.0, 2.0]))

    class Broken(Reference):
        dim = 3

        def sample(self, times):
            return np.full((len(times), 2), 1.0)

    x = np.concatenate([Q_HOME, np.zeros(NQ)])
    with pytest.raises(InputError, match="reference"):
        htmpc_default.step(0.0, x, [EEPositionTask(Broken())])


def test_inconsistent_bounds_are_rejected():
    lower = RobotLimits().q_lower.copy()
    lower[3] = 4.0
    with pytest.raises(ConfigError, match="q_lower >= q_upper"):
        RobotLimits(q_lower=lower)
    with pytest.raises(ConfigError):
        RobotLimits(v_max=-np.ones(9))
    with pytest.raises(ConfigError):
        HTMPCConfig(horizon=0)


class _FailingQP(QPSolver):
    def solve(self, p_nz, q, a_nz, b):
        raise SolverError("injected failure", status="NumericalError")


def test_qp_failure_falls_back_to_shifted_plan_then_stop():
    ht = HTMPC(HTMPCConfig(max_fallback_steps=2))
    x = np.concatenate([Q_HOME, np.zeros(NQ)])
    x[NQ] = 0.4  # base moving at 0.4 m/s
    task = EEPositionTask(ConstantReference(EE_HOME + [0.1, 0.0, 0.0]))
    good = ht.step(0.0, x, [task])
    assert good.status.fallback is None
    solver = ht._levels[("ee",)]
    solver.qp_solver = _FailingQP(solver.qp_solver.p_pattern, solver.qp_solver.a_pattern, solver.qp_solver.n_eq,
                                  ht.config.qp)
    kinds = []
    for k in range(1, 5):
        r = ht.step(0.1 * k, x, [task])
        assert r.plan.is_finite()
        kinds.append(r.status.fallback)
    assert kinds == ["shifted", "shifted", "stop", "stop"]
    stop = r.plan
    assert np.all(np.abs(stop.inputs) <= ht.config.limits.a_max + 1e-12)
    assert np.allclose(stop.states[-1, NQ:], 0.0)  # at rest by the end of the horizon
    assert ht.fallback_count == 4


def test_per_level_tolerances():
    cfg = HTMPCConfig(lex_tolerance=(0.002, 0.01))
    assert cfg.tolerance(1) == 0.002 and cfg.tolerance(2) == 0.01 and cfg.tolerance(3) == 0.01
    with pytest.raises(ConfigError):
        HTMPCConfig(lex_tolerance=(-1.0,))
    with pytest.raises(ConfigError):
        HTMPCConfig(lex_tolerance=())
    # A tuple with the same value as a scalar gives the same closed loop.
    runs = []
    for tol in (1e-3, (1e-3,)):
        ht = HTMPC(HTMPCConfig(lex_tolerance=tol))
        runs.append(simulate(ht, square_wave_tasks(ht), home_state(ht), SimConfig(duration=1.0)).x)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_warm_up_sets_up_the_qp_solvers_and_leaves_the_controller_reset():
    ht = HTMPC()
    ht.warm_up(("ee", "base"))
    levels = [ht._levels[key] for key in (("ee",), ("ee", "base"))]
    assert all(level.qp_solver.ready for level in levels)  # built: no set-up in the first step
    assert ht._previous is None and not ht.u_prev.any() and ht.fallback_count == 0
    # The first real step is the one a fresh controller computes (warm-up leaves no trace in the plan).
    fresh = HTMPC()
    tasks = [EEPositionTask(ConstantReference(EE_HOME + [0.0, 0.1, 0.0])),
             BasePositionTask(ConstantReference([0.5, 0.2]))]
    x = np.concatenate([Q_HOME, np.zeros(NQ)])
    warmed, cold = ht.step(0.0, x, tasks), fresh.step(0.0, x, tasks)
    # Equal to the QP tolerance: Clarabel scales each problem by the data it was built with (DAQP starts from
    # the warm-up's active set).
    np.testing.assert_allclose(warmed.plan.inputs, cold.plan.inputs, atol=1e-4)
