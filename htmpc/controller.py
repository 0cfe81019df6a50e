"""HTMPC (Algorithm 2 of the paper): one STMPC per task of the window, in priority order.

Level l starts from level l-1's solution and is constrained lexicographically by the optimal errors
of levels 1..l-1. The first level starts from the previous plan shifted by one step (zero appended) and
re-predicted from the measured state.

A failed or non-finite solve never becomes a command: a failure at level l > 1 keeps level l-1's plan;
a failure at level 1 serves the shifted previous plan, and after ``max_fallback_steps`` consecutive
failures (or with no previous plan) a plan that brakes every joint to rest.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from htmpc.blas import limit_openblas_threads
from htmpc.codegen import BufferedFunction, CodegenSettings, compile_functions
from htmpc.config import HTMPCConfig
from htmpc.errors import InputError, SolverError
from htmpc.layout import Layout, rollout
from htmpc.lexform import LexBound
from htmpc.model import CollisionModel, Kinematics, RobotModel
from htmpc.params import NQ, NU, NX
from htmpc.plan import Plan, stopping_plan
from htmpc.qp import make_qp_solver
from htmpc.references import ConstantReference
from htmpc.sqp import LevelResult, LevelSolver, Timings
from htmpc.stmpc import LevelProblem, SymbolicModel, constants_vector, horizon_sqrt_weights
from htmpc.tasks import TASK_TYPES, TrackingTask, task_type
from htmpc.validation import as_finite_array
from mm_description.limits import PLAUSIBLE_ANGLE_RAD, PLAUSIBLE_COORDINATE_M
from mm_description.task_kinds import BASE, BASE_POSE, EE

log = logging.getLogger(__name__)

PLAUSIBLE_Q = np.array([PLAUSIBLE_COORDINATE_M, PLAUSIBLE_COORDINATE_M, *([PLAUSIBLE_ANGLE_RAD] * (NQ - 2))])
"""|q| of a measured state the controller plans from [m, m, rad...]: the message plausibility bounds. A
finite state outside the position bounds but within these is planned from: the relaxed barriers are
defined there (their quadratic branch), so the plan leads back into the bounds; beyond them it is garbage."""

WARM_UP_OFFSETS: dict[str, tuple[float, ...]] = {EE.name: (0.05, 0.0, 0.05), BASE.name: (0.1, 0.0),
                                                 BASE_POSE.name: (0.1, 0.0, 0.0)}
"""Target of each task kind in :meth:`HTMPC.warm_up`: its point at home plus this [m | rad] (zero if absent)."""


@dataclass(frozen=True)
class LevelStatus:
    """Per-level outcome of one control step."""

    task: str
    error: float
    """Tracking error |e_0| at the measured state [m]."""
    predicted_terminal_error: float
    steps: tuple[float, ...]
    qp_iterations: tuple[int, ...]
    ok: bool


@dataclass(frozen=True)
class StepStatus:
    """What one control step did, for logs and the controller's status message."""

    t: float
    levels: tuple[LevelStatus, ...]
    timings: Timings
    fallback: str | None = None
    """None, ``"level_failed"`` (a lower level kept the plan of the level above), ``"shifted"`` or
    ``"stop"``."""
    message: str = ""

    @property
    def solve_time(self) -> float:
        return self.timings.total


@dataclass(frozen=True)
class StepResult:
    plan: Plan
    status: StepStatus


@dataclass
class _Counters:
    consecutive_failures: int = 0
    fallbacks: int = 0
    events: list[str] = field(default_factory=list)


class HTMPC:
    """The hierarchical-task MPC controller.

    Args:
        config: controller parameters (defaults are the authors').
        robot: robot model; built from the UR10 URDF by default.
        codegen: compile the CasADi functions to C (cached) or interpret them.

    Constructing one sets the process's OpenBLAS to one thread (:mod:`htmpc.blas`).

    ``step(t, x, tasks)`` solves one control step for the measured state ``x`` = [q, v] (18) and the
    task window ``tasks`` (highest priority first) and returns the plan and a status. A state outside the
    position bounds (within :data:`PLAUSIBLE_Q`) is planned from: the soft bounds lead the plan back in.
    """

    KINDS = TASK_TYPES
    """Task kinds the controller tracks, and their task types (every registered kind)."""

    def __init__(self, config: HTMPCConfig | None = None, robot: RobotModel | None = None,
                 codegen: CodegenSettings | None = None) -> None:
        self.config = config or HTMPCConfig()
        self.robot = robot or RobotModel(self.config.limits)
        self.codegen = codegen or CodegenSettings()
        self.layout = Layout(self.config.horizon)
        limit_openblas_threads(1)  # its matrices are small: BLAS threads cost more than they save (htmpc.blas)
        kin = Kinematics(self.robot)
        self._kin = kin
        points = {kind: cls.point(kin) for kind, cls in self.KINDS.items()}
        self._symbolic = SymbolicModel(kin, CollisionModel(), points)
        self._levels: dict[tuple[str, ...], LevelSolver] = {}
        self._previous: Plan | None = None
        self._u_prev = np.zeros(NU)
        self._counters = _Counters()
        self._constants = constants_vector(self.config)
        self._weight_cache: dict[tuple[str, bytes, bytes], np.ndarray] = {}
        self.last_levels: list[LevelResult] = []
        """SQP results of every level solved in the last step (for inspection and tests)."""

    # ----------------------------------------------------------------------------------------------
    def prepare(self, kinds: Sequence[str]) -> None:
        """Build (and compile) the level problems for a window of task kinds, e.g. ("ee", "base")."""
        keys = [tuple(kinds)] if self.config.weighted_sum else [tuple(kinds[: l + 1]) for l in range(len(kinds))]
        missing = [key for key in keys if key not in self._levels]
        if not missing:
            return
        problems = [
            LevelProblem(self._symbolic, self.config, k, self.config.lex_form, self.config.weighted_sum,
                         condensed=self.config.qp.condense)
            for k in missing
        ]
        functions = compile_functions([f for p in problems for f in (p.qp, p.merit)], self.codegen)
        for i, (key, problem) in enumerate(zip(missing, problems, strict=True)):
            # A condensed level's functions give the QP in the inputs already: the backend solves it as it is.
            qp_solver = make_qp_solver(problem.p_pattern, problem.a_pattern, problem.n_eq,
                                       replace(self.config.qp, condense=False))
            self._levels[key] = LevelSolver(
                problem, BufferedFunction(functions[2 * i]), BufferedFunction(functions[2 * i + 1]),
                qp_solver, self.config,
            )

    def warm_up(self, kinds: Sequence[str]) -> None:
        """Prepare ``kinds`` and solve one step on it (robot at home, every task a little away), then
        forget it: the QP solvers' one-off set-up (their structure analysis, tens of ms) happens here, not
        in the first control step on such a window. Leaves the controller as :meth:`reset` does."""
        self.prepare(kinds)
        q = self.robot.q_home
        tasks: list[TrackingTask] = []
        for cls in map(task_type, kinds):
            offset = np.array(WARM_UP_OFFSETS.get(cls.kind, 0.0))
            tasks.append(cls(ConstantReference(cls.measured_point(self.robot, q) + offset)))
        counters = self._counters
        self._counters = _Counters()
        try:
            self.step(0.0, np.concatenate([q, np.zeros(NQ)]), tasks)
        finally:
            self._counters = counters
            self._forget_plan()  # the QP solvers keep their set-up

    def level_problem(self, kinds: Sequence[str]) -> LevelProblem:
        """The STMPC problem solved at level ``len(kinds)`` for a window starting with ``kinds``."""
        self.prepare(kinds)
        return self._levels[tuple(kinds)].problem

    def symbolic_problem(self, kinds: Sequence[str]) -> LevelProblem:
        """The same level problem as :meth:`level_problem`, in SX and the full (uncondensed) form, not compiled:
        for a general NLP solver (the benchmark's IPOPT reference)."""
        return LevelProblem(self._symbolic, self.config, tuple(kinds), self.config.lex_form, self.config.weighted_sum,
                            expression="SX")

    def reset(self) -> None:
        """Forget the previous plan and applied input (e.g. after the robot was stopped externally), and what
        the QP solvers kept from earlier solves: a run after a reset depends on its own data only (Clarabel
        redoes its set-up, tens of ms, in the next step)."""
        self._forget_plan()
        for level in self._levels.values():
            level.qp_solver.reset()

    def _forget_plan(self) -> None:
        self._previous = None
        self._u_prev = np.zeros(NU)
        self._counters.consecutive_failures = 0

    @property
    def fallback_count(self) -> int:
        return self._counters.fallbacks

    # ----------------------------------------------------------------------------------------------
    def _check_inputs(self, x: object, tasks: Sequence[TrackingTask]) -> np.ndarray:
        x = as_finite_array(x, (NX,), "measured state x")
        lim = self.config.limits
        q = x[:NQ]
        if np.any(np.abs(q) > PLAUSIBLE_Q):
            bad = np.flatnonzero(np.abs(q) > PLAUSIBLE_Q)
            raise InputError(f"measured state: positions {bad.tolist()} are implausible: {q[bad]} "
                             f"(|q| <= {PLAUSIBLE_Q[bad]})")
        outside = np.flatnonzero((q < lim.q_lower) | (q > lim.q_upper))
        if outside.size:
            log.debug("HTMPC: positions %s outside the bounds %s..%s: planning back", outside.tolist(),
                      lim.q_lower[outside], lim.q_upper[outside])
        if not tasks:
            raise InputError("the task window is empty; give at least one task")
        for task in tasks:
            task_type(task.kind)  # raises ConfigError listing the known kinds
        return x

    def warm_start(self, x: np.ndarray, t: float) -> np.ndarray:
        """Initial guess: the previous inputs shifted (zero appended), re-predicted from ``x``."""
        n = self.config.horizon
        if self._previous is None:
            us = np.zeros((n, NU))
        else:
            us = np.vstack([self._previous.inputs[1:], np.zeros((1, NU))])
        return self.layout.pack(rollout(x, us, self.config.dt), us)

    def step(self, t: float, x: object, tasks: Sequence[TrackingTask]) -> StepResult:
        """One control step at time ``t`` [s] from the measured state ``x`` for the window ``tasks``; its
        status's timings cover the whole call (``Timings.other``: what the SQP phases leave)."""
        started = time.perf_counter()
        result = self._step(t, x, tasks)
        timings = result.status.timings
        timings.other = max(0.0, time.perf_counter() - started - timings.phases)
        return result

    def _step(self, t: float, x: object, tasks: Sequence[TrackingTask]) -> StepResult:
        x = self._check_inputs(x, tasks)
        cfg = self.config
        kinds = tuple(task.kind for task in tasks)
        self.prepare(kinds)
        refs, weights = self.task_parameters(t, tasks)

        z = self.warm_start(x, t)
        timings = Timings()
        bounds: list[LexBound] = []
        results: list[LevelResult] = []
        fallback, message = None, ""
        levels = [len(tasks)] if cfg.weighted_sum else range(1, len(tasks) + 1)
        try:
            for level in levels:
                solver = self._levels[kinds[:level]]
                p = self.level_parameters(solver.problem, refs[:level], weights[:level], bounds)
                try:
                    result = solver.solve(z, p, bounds, level)
                except SolverError:
                    if level == 1:
                        raise
                    fallback, message = "level_failed", f"level {level} ({tasks[level - 1].name}) failed"
                    log.warning("HTMPC: %s; keeping the plan of level %d", message, level - 1)
                    break
                timings.add(result.timings)
                if not np.all(np.isfinite(result.z)):
                    raise SolverError("non-finite iterate", status="nonfinite", level=level)
                z = result.z
                results.extend([result] * (len(tasks) if cfg.weighted_sum else 1))
                e_star = result.errors[level - 1]
                bounds.append(LexBound(e_star, 0.5 * float(np.sum((weights[level - 1] * e_star.ravel()) ** 2)),
                                       weights[level - 1], cfg.tolerance(level) * tasks[level - 1].lex_scale))
        except SolverError as exc:
            return self._fallback(t, x, tasks, timings, f"level {exc.level}: {exc}")

        self.last_levels = results
        us = self.layout.inputs(z).copy()
        plan = Plan(t, cfg.dt, rollout(x, us, cfg.dt), us)
        self._accept(plan)
        solved = zip(tasks, results, strict=False)
        statuses = tuple(self._level_status(task, res, i) for i, (task, res) in enumerate(solved))
        statuses += tuple(self._unsolved_status(task, x, t) for task in tasks[len(results):])
        return StepResult(plan, StepStatus(t, statuses, timings, fallback, message))

    # ----------------------------------------------------------------------------------------------
    def task_parameters(self, t: float, tasks: Sequence[TrackingTask]) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Reference samples and sqrt weights over the horizon for each task, stacked k-major."""
        n = self.config.horizon
        refs, weights = [], []
        for task in tasks:
            r = task.horizon_reference(t, self.config.dt, n)
            r = as_finite_array(r, (n + 1, task.dim), f"reference of task {task.name!r}")
            refs.append(r.ravel())
            weights.append(self._horizon_weights(task))
        return refs, weights

    def _horizon_weights(self, task: TrackingTask) -> np.ndarray:
        """sqrt weights of ``task`` over the horizon (kept per kind and weights: the same every step)."""
        stage, terminal = np.asarray(task.stage_weight, dtype=float), np.asarray(task.terminal_weight, dtype=float)
        key = (task.kind, stage.tobytes(), terminal.tobytes())
        weights = self._weight_cache.get(key)
        if weights is None:
            scale_q, scale_p = self.config.task_weight_scale(task.kind)
            weights = horizon_sqrt_weights(scale_q * stage, scale_p * terminal, self.config.horizon)
            weights.setflags(write=False)
            if len(self._weight_cache) < 64:  # a handful of weightings in practice; never grows without bound
                self._weight_cache[key] = weights
        return weights

    @property
    def u_prev(self) -> np.ndarray:
        """The input applied last (enters the jerk bounds and the input-rate cost) [m/s^2 | rad/s^2]."""
        return self._u_prev.copy()

    def level_parameters(self, problem: LevelProblem, refs: list[np.ndarray], weights: list[np.ndarray],
                         bounds: list[LexBound]) -> np.ndarray:
        """Parameter vector of a level: last input, references, weights and lexicographic bounds."""
        layout = problem.params
        p = np.empty(layout.size)
        p[layout.u_prev] = self._u_prev
        for sl, r in zip(layout.refs, refs, strict=True):
            p[sl] = r
        for sl, w in zip(layout.sqrt_weights, weights, strict=True):
            p[sl] = w
        for sl, bound in zip(layout.lex, bounds, strict=True):
            p[sl] = problem.lex_form.parameters(bound)
        p[layout.constants] = self._constants
        return p

    def _accept(self, plan: Plan) -> None:
        self._previous = plan
        self._u_prev = plan.inputs[0].copy()
        self._counters.consecutive_failures = 0

    def _fallback(self, t: float, x: np.ndarray, tasks: Sequence[TrackingTask], timings: Timings,
                  reason: str) -> StepResult:
        counters = self._counters
        counters.consecutive_failures += 1
        counters.fallbacks += 1
        if self._previous is not None and counters.consecutive_failures <= self.config.max_fallback_steps:
            plan, kind = self._previous.shifted(x, t), "shifted"
        else:
            plan, kind = stopping_plan(x, t, self.config.dt, self.config.horizon, self.config.limits), "stop"
        if not plan.is_finite():  # cannot happen for a finite x, kept as the last line of defence
            plan, kind = stopping_plan(x, t, self.config.dt, self.config.horizon, self.config.limits), "stop"
        message = f"solve failed ({reason}); fallback: {kind}"
        counters.events.append(message)
        log.warning("HTMPC: %s", message)
        self._previous = plan
        self._u_prev = plan.inputs[0].copy()
        levels = tuple(self._unsolved_status(task, x, t) for task in tasks)
        return StepResult(plan, StepStatus(t, levels, timings, kind, message))

    @staticmethod
    def _level_status(task: TrackingTask, res: LevelResult, index: int) -> LevelStatus:
        e = res.errors[index]
        return LevelStatus(task.name, float(np.linalg.norm(e[0])), float(np.linalg.norm(e[-1])),
                           tuple(res.steps), tuple(res.qp_iterations), True)

    def _unsolved_status(self, task: TrackingTask, x: np.ndarray, t: float) -> LevelStatus:
        return LevelStatus(task.name, task.error(self.robot, x[:NQ], t), float("nan"), (), (), False)
