"""QP backends: DAQP and the condensed formulation give Clarabel's QP steps, on the benchmark's trajectory."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from htmpc.bench import run_benchmark
from htmpc.cli import _qp_settings, format_bench
from htmpc.config import HTMPCConfig, QPSettings
from htmpc.controller import HTMPC
from htmpc.errors import ConfigError
from htmpc.qp import QPResult, QPSolver, daqp_available, make_qp_solver
from htmpc.sim import DoubleIntegratorPlant, home_state, square_wave_tasks
from htmpc.sqp import LevelSolver
from htmpc.stmpc import input_map

needs_daqp = pytest.mark.skipif(not daqp_available(), reason="the daqp package is not installed")
TOL = QPSettings().tolerance


def _variants() -> list[QPSettings]:
    out = [QPSettings(condense=True)]
    if daqp_available():
        out += [QPSettings(backend="daqp"), QPSettings(backend="daqp", condense=True)]
    return out


class _Recorder(QPSolver):
    """Solves with the wrapped solver and keeps a copy of every QP it was given."""

    def __init__(self, inner: QPSolver) -> None:
        super().__init__(inner.p_pattern, inner.a_pattern, inner.n_eq, inner.settings)
        self.inner = inner
        self.qps: list[tuple[np.ndarray, ...]] = []

    def solve(self, p_nz, q, a_nz, b) -> QPResult:
        self.qps.append((p_nz.copy(), q.copy(), a_nz.copy(), b.copy()))
        return self.inner.solve(p_nz, q, a_nz, b)


def _objective_and_violation(solver: QPSolver, qp: tuple[np.ndarray, ...], x: np.ndarray) -> tuple[float, float]:
    p_nz, q, a_nz, b = qp
    rows, colptr, shape = solver.p_pattern
    upper = sp.csc_matrix((p_nz, rows, colptr), shape=shape)
    full = upper + sp.triu(upper, 1).T
    rows, colptr, shape = solver.a_pattern
    residual = sp.csc_matrix((a_nz, rows, colptr), shape=shape) @ x - b
    n_eq = solver.n_eq
    violation = max(float(np.max(np.abs(residual[:n_eq]), initial=0.0)), float(np.max(residual[n_eq:], initial=0.0)))
    return 0.5 * float(x @ (full @ x)) + float(q @ x), violation


@pytest.fixture(scope="module")
def bench_qps():
    """The full QPs (states and inputs) of both levels along the first 3 s of the benchmark's closed loop
    (Clarabel driving)."""
    controller = HTMPC(HTMPCConfig(qp=QPSettings()))
    tasks = square_wave_tasks(controller)
    kinds = tuple(t.kind for t in tasks)
    controller.prepare(kinds)
    recorders = {}
    for key, level in controller._levels.items():
        recorders[key] = level.qp_solver = _Recorder(level.qp_solver)
    plant = DoubleIntegratorPlant(home_state(controller))
    for step in range(30):
        t = 0.1 * step
        result = controller.step(t, plant.x.copy(), tasks)
        for j in range(10):
            plant.apply(result.plan.velocity_command(t + 0.01 * (j + 1), controller.config.limits), 0.01)
    return recorders


@pytest.mark.parametrize("settings", _variants(), ids=lambda s: s.label)
def test_every_backend_solves_the_bench_qps_as_clarabel_does(bench_qps, settings):
    for recorder in bench_qps.values():
        reference = make_qp_solver(recorder.p_pattern, recorder.a_pattern, recorder.n_eq, QPSettings())
        other = make_qp_solver(recorder.p_pattern, recorder.a_pattern, recorder.n_eq, settings)
        assert recorder.qps
        for qp in recorder.qps:  # in order: the active-set backends are warm-started as in the loop
            x_ref = reference.solve(*qp).x
            x = other.solve(*qp).x
            f_ref, v_ref = _objective_and_violation(reference, qp, x_ref)
            f, v = _objective_and_violation(reference, qp, x)
            assert v <= TOL
            assert f == pytest.approx(f_ref, rel=TOL, abs=TOL), settings.label
            # The step itself: equal up to the QP's flat directions (a lexicographic box pins some errors).
            assert np.max(np.abs(x - x_ref)) <= 1e-2


def test_condensing_handles_nonzero_equality_data_and_coupled_hessians():
    """A random QP with every block of P and a right-hand side on the equality rows."""
    rng = np.random.default_rng(3)
    n_e, n_u, m = 6, 4, 5
    n = n_e + n_u
    root = rng.standard_normal((n, n))
    p_full = root @ root.T + np.eye(n)
    upper = sp.csc_matrix(np.triu(p_full))
    a_eq = np.hstack([np.tril(rng.standard_normal((n_e, n_e))) + 3 * np.eye(n_e), rng.standard_normal((n_e, n_u))])
    a = sp.csc_matrix(np.vstack([a_eq, rng.standard_normal((m, n))]))
    q = rng.standard_normal(n)
    b = np.concatenate([rng.standard_normal(n_e), 0.1 * np.abs(rng.standard_normal(m))])
    patterns = ((upper.indices, upper.indptr, upper.shape), (a.indices, a.indptr, a.shape))
    x_ref = make_qp_solver(*patterns, n_e, QPSettings(tolerance=1e-9)).solve(upper.data, q, a.data, b).x
    for settings in _variants():
        x = make_qp_solver(*patterns, n_e, settings).solve(upper.data, q, a.data, b).x
        np.testing.assert_allclose(x, x_ref, atol=1e-5, err_msg=settings.label)


def test_settings_and_labels():
    assert QPSettings().label == "clarabel"
    assert _qp_settings("daqp+condensed") == QPSettings(backend="daqp", condense=True)
    with pytest.raises(ConfigError):
        QPSettings(backend="osqp")  # type: ignore[arg-type]
    with pytest.raises(ConfigError):
        QPSettings(tolerance=0.0)


@needs_daqp
def test_daqp_controller_reset_forgets_the_active_set():
    controller = HTMPC(HTMPCConfig(qp=QPSettings(backend="daqp", condense=True)))
    tasks = square_wave_tasks(controller)
    x = home_state(controller)
    first = controller.step(0.0, x, tasks).plan.inputs
    controller.step(0.1, x, tasks)
    controller.reset()
    np.testing.assert_array_equal(controller.step(0.0, x, tasks).plan.inputs, first)


def test_the_generated_condensed_qp_is_the_full_qp_in_the_inputs(monkeypatch):
    """A condensed level's QP data equal the full QP's with the states eliminated (dz = S du), to rounding."""
    full, condensed = HTMPC(HTMPCConfig(qp=QPSettings())), HTMPC(HTMPCConfig(qp=QPSettings(condense=True)))
    tasks = square_wave_tasks(full)
    kinds = tuple(t.kind for t in tasks)
    plant = DoubleIntegratorPlant(home_state(full))
    seen: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    original = LevelSolver.solve

    def solve(self, z0, p, bounds, level):
        if self.problem.condensed is False:
            seen[level] = (z0.copy(), p.copy())
        return original(self, z0, p, bounds, level)

    monkeypatch.setattr(LevelSolver, "solve", solve)
    for step in range(12):
        t = 0.1 * step
        result = full.step(t, plant.x.copy(), tasks)
        for j in range(10):
            plant.apply(result.plan.velocity_command(t + 0.01 * (j + 1), full.config.limits), 0.01)
    condensed.prepare(kinds)
    s_mat = input_map(full.layout, full.config.dt).toarray()
    for level, (z, p) in seen.items():
        big, small = full._levels[kinds[:level]], condensed._levels[kinds[:level]]
        assert small.problem.condensed and small.problem.n_eq == 0
        p_nz, q, a_nz, b = (d.copy() for d in big.qp_fn.evaluate(z, p)[:4])
        pc_nz, qc, ac_nz, bc = (d.copy() for d in small.qp_fn.evaluate(z, p)[:4])
        upper = _dense(big.problem.p_pattern, p_nz)
        hess = upper + np.triu(upper, 1).T
        n_eq = big.problem.n_eq
        a_in = _dense(big.problem.a_pattern, a_nz)[n_eq:]
        np.testing.assert_allclose(_dense(small.problem.p_pattern, pc_nz), np.triu(s_mat.T @ hess @ s_mat),
                                   rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(qc, s_mat.T @ q, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(_dense(small.problem.a_pattern, ac_nz), a_in @ s_mat, rtol=1e-10, atol=1e-12)
        np.testing.assert_array_equal(bc, b[n_eq:])
    assert set(seen) == {1, 2}


def _dense(pattern, values: np.ndarray) -> np.ndarray:
    rows, colptr, shape = pattern
    return sp.csc_matrix((values, rows, colptr), shape=shape).toarray()


@pytest.mark.slow
def test_bench_runs_the_backends_side_by_side_and_they_agree():
    backends = [QPSettings(), *_variants()]
    report = run_benchmark(ipopt_every=40, backends=backends)
    assert list(report["backends"]) == [b.label for b in backends]
    for label, figures in report["backends"].items():
        assert figures["fallbacks"] == 0, label
        assert figures["agreement_with_reference"]["merit_relative_max"] <= 1e-3, label
        assert figures["htmpc_step_ms"]["total"]["median"] > 0
        assert [g["level"] for g in figures["cost_gap_per_level"]] == [1, 2]
    text = format_bench(report)
    assert all(b.label in text for b in backends) and "x IPOPT" in text
