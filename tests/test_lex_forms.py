"""The lexicographic forms box, cost_stage (the authors' per-stage rows) and cost_total: QP rows, line search."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from htmpc.config import HTMPCConfig, QPSettings
from htmpc.controller import HTMPC
from htmpc.errors import ConfigError
from htmpc.lexform import BOX, COST_STAGE, COST_TOTAL, LexBound, lex_form_named, stage_costs
from htmpc.sim import SimConfig, home_state, simulate, square_wave_tasks
from htmpc.sqp import LevelSolver


def _capture_level2(monkeypatch, form: str) -> tuple[HTMPC, dict]:
    """Run 2 s of the Table I square wave with ``form`` and keep level 2's last linearisation point and step."""
    # Clarabel (interior point, 1e-6 feasibility): the rows are checked to 1e-7 below, tighter than DAQP's
    # active-set tolerance in its least-distance form (tests/test_qp_backends.py compares the two).
    ht = HTMPC(HTMPCConfig(lex_form=lex_form_named(form), lex_tolerance=0.018 if form != "box" else 0.01,
                           qp=QPSettings()))
    seen: dict = {}
    original = LevelSolver.solve

    def solve(self, z0, p, bounds, level):
        if level == 2:
            data = self.qp_fn.evaluate(z0, p)
            p_nz, q, a_nz, b = (np.array(d, copy=True) for d in data[:4])
            dz = self.qp_solver.solve(p_nz, q, a_nz, b).x
            seen.update(z=z0.copy(), p=p.copy(), dz=dz, bounds=list(bounds), solver=self)
        return original(self, z0, p, bounds, level)

    monkeypatch.setattr(LevelSolver, "solve", solve)
    tasks = square_wave_tasks(ht)
    simulate(ht, tasks, home_state(ht), SimConfig(duration=2.0))
    return ht, seen


def _stage_costs_at(solver: LevelSolver, z: np.ndarray, p: np.ndarray, sqrt_w: np.ndarray) -> np.ndarray:
    _, errors = solver._evaluate_merit(z, p)
    return stage_costs(errors[0], sqrt_w)


@pytest.mark.parametrize("form", ["cost_stage", "cost_total"])
def test_cost_rows_hold_in_the_qp_solution(monkeypatch, form):
    ht, seen = _capture_level2(monkeypatch, form)
    solver, z, p, dz = seen["solver"], seen["z"], seen["p"], seen["dz"]
    bound: LexBound = seen["bounds"][0]
    n = ht.config.horizon
    problem = solver.problem
    assert problem.n_ineq == (n if form == "cost_stage" else 1)  # one row per stage, or one on the total
    # The linearised rows, rebuilt independently by central differences of the stage costs along dz.
    eps = 1e-6
    j0 = _stage_costs_at(solver, z, p, bound.sqrt_weights)
    slope = (_stage_costs_at(solver, z + eps * dz, p, bound.sqrt_weights)
             - _stage_costs_at(solver, z - eps * dz, p, bound.sqrt_weights)) / (2 * eps)
    if form == "cost_stage":
        assert np.all(j0 + slope <= bound.stage_costs + 1e-7)
        assert np.any(slope != 0.0)
    else:
        assert j0.sum() + slope.sum() + 0.5 * float(np.sum((bound.sqrt_weights[:3] * bound.errors[0]) ** 2)) \
            <= bound.cost + 1e-7


def test_box_rows_hold_in_the_qp_solution(monkeypatch):
    ht, seen = _capture_level2(monkeypatch, "box")
    solver, z, p, dz = seen["solver"], seen["z"], seen["p"], seen["dz"]
    bound: LexBound = seen["bounds"][0]
    assert solver.problem.n_ineq == 2 * 3 * ht.config.horizon
    eps = 1e-6
    e_plus = solver._evaluate_merit(z + eps * dz, p)[1][0]
    e_minus = solver._evaluate_merit(z - eps * dz, p)[1][0]
    e0 = solver._evaluate_merit(z, p)[1][0]
    linear = e0 + (e_plus - e_minus) / (2 * eps)
    assert np.all(np.abs(linear[1:]) <= np.abs(bound.errors[1:]) + 1e-7)


def test_line_search_takes_the_max_over_stages_for_cost_stage():
    """A trial that lowers the total cost but raises one stage is refused per stage, accepted on the total."""
    ht = HTMPC(HTMPCConfig(lex_form=COST_STAGE, lex_tolerance=0.0))
    ht_total = HTMPC(HTMPCConfig(lex_form=COST_TOTAL, lex_tolerance=0.0))
    n = ht.config.horizon
    e_star = np.full((n + 1, 3), 0.01)
    sqrt_w = np.ones((n + 1) * 3)
    bound = LexBound(e_star, 0.5 * float(np.sum(e_star**2)), sqrt_w)
    trial = e_star * 0.5
    trial[4] = 0.012  # one stage above its bound, the total well below
    for controller, expect_ok in ((ht, False), (ht_total, True)):
        controller.prepare(("ee", "base"))
        solver = controller._levels[("ee", "base")]
        violation = solver._lex_violation([trial, np.zeros((n + 1, 2))], [bound])
        assert (violation <= 0.0) is expect_ok


def test_stage_costs_and_bounds():
    e = np.array([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0]])
    w = np.sqrt(np.array([1.0, 1.0, 1.0, 1.0, 10.0, 10.0]))
    np.testing.assert_allclose(stage_costs(e, w), [2.0, 10.0])  # k = 1..N; stage 0 has no row
    assert LexBound(e, 0.0, w).stage_costs.shape == (2,)


def test_an_unknown_form_name_is_refused_with_the_valid_names():
    with pytest.raises(ConfigError, match=r"\['box', 'cost_stage', 'cost_total'\], got 'cost'"):
        lex_form_named("cost")
    assert lex_form_named("cost_total") is COST_TOTAL


def test_the_configuration_takes_a_form_not_its_name():
    with pytest.raises(ConfigError, match="lex_form_named.*cost_stage"):
        HTMPCConfig(lex_form="cost_stage")  # type: ignore[arg-type]


def test_a_task_with_a_smaller_lex_scale_gives_way_less_to_the_tasks_below_it():
    """The square wave's EE task (level 1) gives way to the base's pull by up to delta per step; the same task
    with lex_scale 0.1 (what the planner gives an EE held until an event) keeps the EE closer, and the base
    still moves toward its peak."""
    outcomes = {}
    for scale in (1.0, 0.1):
        ht = HTMPC(HTMPCConfig())
        ee, base = square_wave_tasks(ht)
        result = simulate(ht, [replace(ee, lex_scale=scale), base], home_state(ht), SimConfig(duration=4.0))
        outcomes[scale] = (float(np.max(result.errors[:, 0])), float(result.errors[-1, 1]),
                           float(result.errors[0, 1]))
    (ee_wide, _, _), (ee_tight, base_end, base_start) = outcomes[1.0], outcomes[0.1]
    assert ee_tight < 0.5 * ee_wide, outcomes
    assert base_end < base_start - 0.1, outcomes  # the base still advanced toward the wave's peak


def test_the_line_search_allows_a_bound_its_own_tolerance():
    solver = LevelSolver.__new__(LevelSolver)
    solver.problem = type("P", (), {"lex_form": BOX})()
    solver.config = HTMPCConfig(lex_tolerance=0.01)
    errors = [np.array([[0.0], [0.015]])]  # one stage past the bound 0.01 by 0.005
    bound = LexBound(np.array([[0.0], [0.01]]), 0.0, np.ones(2))
    assert solver._lex_violation(errors, [bound]) == pytest.approx(-0.005)  # within the config's delta 0.01
    tight = LexBound(bound.errors, 0.0, np.ones(2), tolerance=0.001)
    assert solver._lex_violation(errors, [tight]) == pytest.approx(0.004)  # beyond its own delta 0.001


def test_the_command_line_names_a_form_and_refuses_an_unknown_one(capsys):
    from htmpc.cli import _config, build_parser

    parser = build_parser()
    assert _config(parser.parse_args(["sim", "--lex-form", "cost_total"])).lex_form is COST_TOTAL
    assert _config(parser.parse_args(["sim"])).lex_form is BOX  # the parameter set's
    with pytest.raises(SystemExit):
        parser.parse_args(["sim", "--lex-form", "cost"])
    assert "'box', 'cost_stage', 'cost_total'" in capsys.readouterr().err
