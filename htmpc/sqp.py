"""SQP for one STMPC level: Gauss-Newton QP step, then a backtracking line search.

A trial step t dz is accepted when it decreases the level's merit sufficiently (Armijo,
merit(z + t dz) <= merit(z) + alpha t grad.dz) and keeps every higher level's lexicographic constraint
within its tolerance delta (the only place delta enters), the violation as its form measures it
(:meth:`htmpc.lexform.LexForm.violation`):
  box:        max_{k>=1, p} |e_i,kp(z + t dz)| - |e*_i,kp| <= delta
  cost_stage: max_{k>=1} J_i,k(z + t dz) - J*_i,k <= delta   (the authors' per-stage form)
  cost_total: J_i(z + t dz) - J_i* <= delta
If no step of the backtracking sequence is accepted, the iterate is kept (t = 0). Trial points are
re-predicted from x_0 and their inputs, so every iterate satisfies the dynamics exactly (the QP
solver's equality residual, ~1e-6 per iteration, would otherwise accumulate).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from htmpc.codegen import BufferedFunction
from htmpc.config import HTMPCConfig
from htmpc.errors import SolverError
from htmpc.layout import rollout
from htmpc.lexform import LexBound
from htmpc.params import NX
from htmpc.qp import QPSolver
from htmpc.stmpc import LevelProblem


@dataclass
class Timings:
    """Wall time [s] spent per phase; ``other`` is the rest of a control step (references and weights, warm
    start, parameters, the plan's rollout, statuses), so that ``total`` is the whole step."""

    linearise: float = 0.0
    qp: float = 0.0
    line_search: float = 0.0
    other: float = 0.0

    def add(self, other: Timings) -> None:
        self.linearise += other.linearise
        self.qp += other.qp
        self.line_search += other.line_search
        self.other += other.other

    @property
    def phases(self) -> float:
        """linearise + QP + line search [s]."""
        return self.linearise + self.qp + self.line_search

    @property
    def total(self) -> float:
        return self.phases + self.other


@dataclass(frozen=True)
class LevelResult:
    """Outcome of the SQP at one level.

    Attributes:
        z: final iterate.
        errors: residuals e_i at ``z`` for every level i <= l, each (N+1, s_i) [m].
        merit: the level's objective at ``z``.
        steps: accepted step size per SQP iteration (0 = line search rejected every trial).
        qp_iterations: interior-point iterations per SQP iteration.
    """

    z: np.ndarray
    errors: list[np.ndarray]
    merit: float
    steps: list[float]
    qp_iterations: list[int]
    timings: Timings = field(default_factory=Timings)


class LevelSolver:
    """Runs SQP iterations of one :class:`LevelProblem` with a persistent QP solver."""

    def __init__(self, problem: LevelProblem, qp_fn: BufferedFunction, merit_fn: BufferedFunction,
                 qp_solver: QPSolver, config: HTMPCConfig) -> None:
        self.problem = problem
        self.qp_fn = qp_fn
        self.merit_fn = merit_fn
        self.qp_solver = qp_solver
        self.config = config
        n1 = problem.layout.horizon + 1
        self._dims = [(s.stop - s.start) // n1 for s in problem.params.refs]

    def _project(self, z: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """Re-predict the states from ``x0`` and the inputs, removing the QP's equality residual."""
        lay = self.problem.layout
        lay.states(z)[:] = rollout(x0, lay.inputs(z), self.config.dt)
        return z

    def _evaluate_merit(self, z: np.ndarray, p: np.ndarray) -> tuple[float, list[np.ndarray]]:
        return self._merit_of(self.merit_fn.evaluate(z, p))

    def _merit_of(self, out: list[np.ndarray]) -> tuple[float, list[np.ndarray]]:
        """Merit and residuals from outputs [merit, e_1, ..., e_l] of the merit function."""
        n1 = self.problem.layout.horizon + 1
        errors = [out[1 + i].reshape(n1, d).copy() for i, d in enumerate(self._dims)]
        return float(out[0][0]), errors

    def _lex_violation(self, errors: list[np.ndarray], bounds: list[LexBound]) -> float:
        """Largest violation of the higher levels' lexicographic constraints beyond their tolerance delta_i
        (<= 0 when the trial point is acceptable)."""
        worst = -np.inf
        for level, (e, bound) in enumerate(zip(errors, bounds, strict=False), start=1):
            violation = self.problem.lex_form.violation(e, bound)
            delta = self.config.tolerance(level) if bound.tolerance is None else bound.tolerance
            worst = max(worst, violation - delta)
        return worst

    def solve(self, z0: np.ndarray, p: np.ndarray, bounds: list[LexBound], level: int) -> LevelResult:
        """Run ``config.max_iter`` SQP iterations from ``z0`` with parameters ``p``."""
        cfg, ls = self.config, self.config.line_search
        timings = Timings()
        z = z0.copy()
        x0 = z0[:NX].copy()
        steps, qp_iters = [], []
        merit, errors = np.nan, list[np.ndarray]()  # set by the first iteration (max_iter >= 1)
        for iteration in range(cfg.max_iter):
            t0 = time.perf_counter()
            out = self.qp_fn.evaluate(z, p)
            p_nz, q, a_nz, b = out[:4]
            if iteration == 0:  # later iterates are accepted trial points, whose merit is known
                merit, errors = self._merit_of(out[4:])
            if not np.isfinite(p_nz.sum() + q.sum() + a_nz.sum() + b.sum()):  # NaN or Inf anywhere
                raise SolverError("non-finite QP data (linearisation)", status="nonfinite", level=level)
            t1 = time.perf_counter()
            try:
                result = self.qp_solver.solve(p_nz, q, a_nz, b)
            except SolverError as exc:
                exc.level = level
                raise
            t2 = time.perf_counter()
            slope = float(q @ result.x)
            dz = self.problem.full_step(result.x)
            accepted = 0.0
            step = 1.0
            for _ in range(ls.max_backtracks + 1):
                trial = self._project(z + step * dz, x0)
                m_trial, e_trial = self._evaluate_merit(trial, p)
                if (np.isfinite(m_trial) and m_trial <= merit + ls.alpha * step * slope
                        and self._lex_violation(e_trial, bounds) <= 0.0):
                    z, merit, errors, accepted = trial, m_trial, e_trial, step
                    break
                step *= ls.beta
            t3 = time.perf_counter()
            timings.linearise += t1 - t0
            timings.qp += t2 - t1
            timings.line_search += t3 - t2
            steps.append(accepted)
            qp_iters.append(result.iterations)
        return LevelResult(z=z, errors=errors, merit=merit, steps=steps, qp_iterations=qp_iters, timings=timings)
