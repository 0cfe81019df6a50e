"""HTIDKC: hierarchical inverse differential kinematics control by cascaded QPs, the paper's baseline.

After Escande, Mansard, Wieber 2014 ("Hierarchical quadratic programming", IJRR), with the task set of
REFERENCE.md ("HTIDKC baseline"). Every control period the commanded joint velocity q̇ (9) solves a
lexicographic sequence of levels, highest priority first:

1. joints & collision, inequalities G q̇ <= h:
   ±q̇ <= (κ_b/dt)(limit - q) (position bounds), |q̇| <= v_max, |q̇ - q̇_prev| <= a_max dt, and the
   self-collision velocity damper -J_d q̇ <= (κ_c/dt)(d(q) - margin);
2. one equality level per task of the window, J q̇ = -κ (f(q) - r(t)) + ṙ(t):
   end effector (J = ∂p_ee/∂q, κ_EE 0.5 1/s), base (J = [I₂ 0], κ_base 0.3 1/s).

Level k solves min ½|w_k|² + ½ρ|q̇|² subject to its own rows relaxed by the slack w_k and every earlier
level's rows with that level's optimal slack w*_i fixed (an inequality level keeps G q̇ <= h + w*,
w* >= 0, i.e. the optimal violation of the rows it could not satisfy). The cascade and ρ = 0.01 follow
the authors' implementation (utiasDSL/mobile_manipulation, ``mmseq_control/HTIDKC.py``), except that the
constraint level is not regularised by default (``constraint_regularisation``): there the term ½ρ|q̇|²
pulls q̇ toward zero against the acceleration bound and would leave a spurious slack ρ/(1+ρ)|q̇_prev|
on the braking side, i.e. up to ~0.5 rad/s² of extra deceleration at 1 rad/s.

Each QP is small and dense (9 velocities + the level's slacks) and solved by Clarabel through
:mod:`htmpc.qp`; the kinematic quantities of one control step come from one compiled CasADi function.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import casadi as ca
import numpy as np

from htmpc.codegen import BufferedFunction, CodegenSettings, compile_functions
from htmpc.config import QPSettings
from htmpc.errors import ConfigError, InputError, SolverError
from htmpc.model import CollisionModel, Kinematics, RobotModel
from htmpc.params import NQ, NV, NX, RobotLimits
from htmpc.qp import QPSolver, make_qp_solver
from htmpc.references import ConstantReference, PiecewiseConstantReference, Reference
from htmpc.sqp import Timings
from htmpc.tasks import BasePositionTask, EEPositionTask, TrackingTask
from htmpc.validation import as_finite_array

log = logging.getLogger(__name__)

CONSTRAINT_LEVEL = "joints_collision"
"""Name of the first (inequality) level in statuses."""

RATE_STEP = 1e-3
"""Half-width of the central difference that estimates a reference's velocity [s]."""


@dataclass(frozen=True)
class HTIDKCConfig:
    """Parameters of the HTIDKC baseline (defaults: REFERENCE.md, "HTIDKC baseline").

    Attributes:
        dt: control period [s] (the command is sent at 1/dt = 50 Hz).
        ee_gain: κ_EE of the end-effector task [1/s].
        base_gain: κ_base of the base task [1/s].
        bound_gain: κ of the position-bound damper ±q̇ <= (κ/dt)(limit - q) [-].
        collision_gain: κ of the self-collision damper [-].
        collision_margin: required signed distance between collision spheres [m].
        regularisation: ρ of ½ρ|q̇|² in every task level [1/(rad/s)², relative to ½|w|²].
        constraint_regularisation: ρ of the constraint level (the authors' code uses ``regularisation``).
        self_collision: include the self-collision rows.
        limits: position, velocity and acceleration bounds.
        qp: QP backend settings.
    """

    dt: float = 1.0 / 50.0
    ee_gain: float = 0.5
    base_gain: float = 0.3
    bound_gain: float = 0.02
    collision_gain: float = 0.02
    collision_margin: float = 0.05
    regularisation: float = 0.01
    constraint_regularisation: float = 0.0
    self_collision: bool = True
    limits: RobotLimits = field(default_factory=RobotLimits)
    qp: QPSettings = field(default_factory=lambda: QPSettings(tolerance=1e-8))
    """Tighter than HTMPC's 1e-6: each level's slack is handed on as a hard bound to the next."""

    def __post_init__(self) -> None:
        if not self.dt > 0:
            raise ConfigError(f"HTIDKCConfig.dt must be > 0 s, got {self.dt}")
        positive = ("ee_gain", "base_gain", "bound_gain", "collision_gain")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(f"HTIDKCConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("collision_margin", "regularisation", "constraint_regularisation"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"HTIDKCConfig.{name} must be >= 0, got {getattr(self, name)}")

    def gain(self, kind: str) -> float:
        """κ of a task kind [1/s]."""
        gains = {EEPositionTask.kind: self.ee_gain, BasePositionTask.kind: self.base_gain}
        if kind not in gains:
            raise ConfigError(f"HTIDKC: task kind {kind!r} unknown; known kinds: {sorted(gains)}")
        return gains[kind]


def reference_rate(reference: Reference, t: float) -> np.ndarray:
    """Velocity ṙ(t) of a reference [m/s].

    Piecewise-constant references (waypoints, the square wave) have zero velocity: their steps are
    set-point changes, not motions. Others are differentiated centrally over ±``RATE_STEP``, which is
    exact on every linear segment of a straight line.
    """
    if isinstance(reference, ConstantReference | PiecewiseConstantReference):
        return np.zeros(reference.dim)
    samples = reference.sample(np.array([t - RATE_STEP, t + RATE_STEP]))
    return (samples[1] - samples[0]) / (2 * RATE_STEP)


@dataclass(frozen=True)
class KinematicsSample:
    """Kinematic quantities at one configuration q.

    Attributes:
        points: tracked point f(q) of each task kind (dim) [m], by wire name.
        jacobians: ∂f/∂q of each task kind (dim, 9) [m/m | m/rad], by wire name.
        distances: signed distance of each collision pair (n_pairs) [m].
        distance_jacobian: ∂d/∂q (n_pairs, 9) [m/rad | -].
    """

    points: Mapping[str, np.ndarray]
    jacobians: Mapping[str, np.ndarray]
    distances: np.ndarray
    distance_jacobian: np.ndarray


class IDKCKinematics:
    """One compiled CasADi function q -> (f_i, ∂f_i/∂q for each task kind i, d, ∂d/∂q), evaluated into
    preallocated buffers. Each task class gives its point and Jacobian (:meth:`TrackingTask.point`,
    :meth:`TrackingTask.jacobian`)."""

    def __init__(self, robot: RobotModel, collision: CollisionModel | None, codegen: CodegenSettings,
                 kinds: Mapping[str, type[TrackingTask]]) -> None:
        kin = Kinematics(robot)
        dist = collision.distances(kin) if collision is not None and collision.pairs else ca.SX.zeros(0, 1)
        self.n_pairs = int(dist.numel())
        self.dims = {kind: cls.dim for kind, cls in kinds.items()}
        d_jac = ca.jacobian(dist, kin.q)
        self.distance_jacobian_mask = np.array(ca.DM.ones(d_jac.sparsity()).full(), dtype=bool)
        outputs, names = [], []
        for kind, cls in kinds.items():
            outputs += [cls.point(kin), ca.densify(cls.jacobian(kin))]
            names += [kind, f"{kind}_jacobian"]
        fn = ca.Function("htidkc_kinematics", [kin.q], [*outputs, ca.densify(dist), ca.densify(d_jac)],
                         ["q"], [*names, "distances", "distance_jacobian"])
        self._fn = BufferedFunction(compile_functions([fn], codegen)[0])

    def evaluate(self, q: np.ndarray) -> KinematicsSample:
        """All quantities at ``q`` (9) [m, m, rad, rad x6] (copies, safe to keep)."""
        *values, dist, d_jac = self._fn.evaluate(q)
        points, jacobians = {}, {}
        for i, (kind, dim) in enumerate(self.dims.items()):
            points[kind] = values[2 * i].copy()
            jacobians[kind] = values[2 * i + 1].reshape((dim, NQ), order="F").copy()
        return KinematicsSample(points, jacobians, dist.copy(), d_jac.reshape((self.n_pairs, NQ), order="F").copy())


@dataclass(frozen=True)
class EqualityRows:
    """A linearised task J q̇ = rhs.

    Attributes:
        name: task name.
        jacobian: J (dim, 9).
        rhs: -κ (f(q) - r) + ṙ (dim) [m/s].
        error: |f(q) - r| at the measured state [m].
    """

    name: str
    jacobian: np.ndarray
    rhs: np.ndarray
    error: float


@dataclass(frozen=True)
class InequalityRows:
    """The constraint level G q̇ <= h; ``mask`` marks the entries of G that can be nonzero."""

    matrix: np.ndarray
    bound: np.ndarray
    mask: np.ndarray


def constraint_rows(q: np.ndarray, qdot_prev: np.ndarray, sample: KinematicsSample,
                    config: HTIDKCConfig, distance_mask: np.ndarray) -> InequalityRows:
    """Position, velocity, acceleration and self-collision rows at ``q`` with the previous command ``qdot_prev``."""
    lim, dt = config.limits, config.dt
    eye = np.eye(NV)
    position = config.bound_gain / dt
    collision = config.collision_gain / dt
    matrix = np.vstack([eye, -eye, eye, -eye, eye, -eye, -sample.distance_jacobian])
    bound = np.concatenate([
        position * (lim.q_upper - q), position * (q - lim.q_lower),
        lim.v_max, lim.v_max,
        lim.a_max * dt + qdot_prev, lim.a_max * dt - qdot_prev,
        collision * (sample.distances - config.collision_margin),
    ])
    mask = np.vstack([np.tile(eye.astype(bool), (6, 1)), distance_mask])
    return InequalityRows(matrix, bound, mask)


class _LevelQP:
    """One cascade level, min ½ y'P y s.t. A y + s = b, s in {0}^n_eq x R+^n_ineq, for a fixed mask of A.

    ``y`` = [q̇ (9), slack]; P is diagonal. Dense matrices are passed; only the masked entries are sent.
    """

    def __init__(self, mask: np.ndarray, n_eq: int, settings: QPSettings) -> None:
        n_rows, n_vars = mask.shape
        cols, rows = np.nonzero(mask.T)  # column-major order, as CSC stores them
        colptr = np.concatenate([[0], np.cumsum(mask.sum(axis=0))]).astype(np.int64)
        self._rows, self._cols = rows, cols
        diag = np.arange(n_vars, dtype=np.int64)
        p_pattern = (diag, np.arange(n_vars + 1, dtype=np.int64), (n_vars, n_vars))
        a_pattern = (rows.astype(np.int64), colptr, (n_rows, n_vars))
        self._solver: QPSolver = make_qp_solver(p_pattern, a_pattern, n_eq, settings)
        self._zeros = np.zeros(n_vars)

    def reset(self) -> None:
        self._solver.reset()

    def solve(self, p_diag: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, int]:
        """Solution y and the interior-point iteration count; raises :class:`SolverError`."""
        result = self._solver.solve(p_diag, self._zeros, a[self._rows, self._cols], b)
        return result.x, result.iterations


@dataclass(frozen=True)
class LevelSolution:
    """Outcome of one cascade level.

    Attributes:
        name: level name (``CONSTRAINT_LEVEL`` or the task name).
        qdot: the level's optimal q̇ (9).
        slack: optimal slack w* [m/s for tasks; the rows' units for the constraint level].
        iterations: interior-point iterations.
    """

    name: str
    qdot: np.ndarray
    slack: np.ndarray
    iterations: int


class CascadedQP:
    """Lexicographic least squares by a cascade of QPs over q̇, one per level, solvers cached per structure."""

    def __init__(self, regularisation: float, constraint_regularisation: float, settings: QPSettings) -> None:
        self.regularisation = regularisation
        self.constraint_regularisation = constraint_regularisation
        self.settings = settings
        self._solvers: dict[tuple, _LevelQP] = {}

    def reset(self) -> None:
        """Every cached solver forgets its earlier solves."""
        for solver in self._solvers.values():
            solver.reset()

    def _solver(self, key: tuple, mask: Callable[[], np.ndarray], n_eq: int) -> _LevelQP:
        """The cached solver of a level structure; ``mask`` builds its constraint mask on first use."""
        if key not in self._solvers:
            self._solvers[key] = _LevelQP(mask(), n_eq, self.settings)
        return self._solvers[key]

    def solve_constraints(self, rows: InequalityRows) -> LevelSolution:
        """Level 1: min ½|w|² + ½ρ₀|q̇|² s.t. G q̇ - w <= h; w* = max(G q̇* - h, 0)."""
        m = rows.bound.size
        solver = self._solver(("constraints", m), lambda: np.hstack([rows.mask, np.eye(m, dtype=bool)]), 0)
        p_diag = np.concatenate([np.full(NV, self.constraint_regularisation), np.ones(m)])
        y, iterations = solver.solve(p_diag, np.hstack([rows.matrix, -np.eye(m)]), rows.bound)
        qdot = y[:NV]
        return LevelSolution(CONSTRAINT_LEVEL, qdot, np.maximum(rows.matrix @ qdot - rows.bound, 0.0), iterations)

    def solve_task(self, task: EqualityRows, above: Sequence[tuple[EqualityRows, np.ndarray]],
                   rows: InequalityRows, constraint_slack: np.ndarray) -> LevelSolution:
        """A task level: min ½|w|² + ½ρ|q̇|² s.t. J q̇ - w = rhs, the levels ``above`` (rows, w*) kept.

        Equality levels above keep J_i q̇ = rhs_i + w*_i; the constraint level keeps G q̇ <= h + w*_0.
        """
        d = task.rhs.size
        dims = tuple(eq.rhs.size for eq, _ in above) + (d,)
        n_eq = sum(dims)
        eq_a = np.vstack([eq.jacobian for eq, _ in above] + [task.jacobian])
        slack_cols = np.vstack([np.zeros((n_eq - d, d)), -np.eye(d)])
        a = np.vstack([np.hstack([eq_a, slack_cols]), np.hstack([rows.matrix, np.zeros((rows.bound.size, d))])])
        b = np.concatenate([eq.rhs + w for eq, w in above] + [task.rhs, rows.bound + constraint_slack])

        def mask() -> np.ndarray:
            return np.vstack([
                np.hstack([np.ones((n_eq, NV), dtype=bool), slack_cols != 0]),
                np.hstack([rows.mask, np.zeros((rows.bound.size, d), dtype=bool)]),
            ])

        solver = self._solver(("task", dims, rows.bound.size), mask, n_eq)
        p_diag = np.concatenate([np.full(NV, self.regularisation), np.ones(d)])
        y, iterations = solver.solve(p_diag, a, b)
        qdot = y[:NV]
        return LevelSolution(task.name, qdot, task.jacobian @ qdot - task.rhs, iterations)


@dataclass(frozen=True)
class IDKCLevelStatus:
    """Per-level outcome of one control step.

    Attributes:
        name: level name.
        slack_norm: |w*| of the level when it was solved (nan if not solved) [m/s | row units].
        residual_norm: the level's violation at the final command: |J q̇ - rhs| for a task,
            |max(G q̇ - h, 0)| for the constraint level.
        error: tracking error |f(q) - r(t)| at the measured state [m] (nan for the constraint level).
        iterations: interior-point iterations (0 if not solved).
        ok: the level was solved.
    """

    name: str
    slack_norm: float
    residual_norm: float
    error: float
    iterations: int
    ok: bool


@dataclass(frozen=True)
class IDKCStatus:
    """What one control step did.

    ``fallback`` is None, ``"level_failed"`` (a lower task level failed; the command is the last solved
    task level's) or ``"stop"`` (no task level solved; the command brakes within the acceleration bound).
    """

    t: float
    levels: tuple[IDKCLevelStatus, ...]
    timings: Timings
    fallback: str | None = None
    message: str = ""

    @property
    def solve_time(self) -> float:
        """Wall time of the step [s]."""
        return self.timings.total


@dataclass(frozen=True)
class IDKCStep:
    """The command q̇ (9) [m/s, m/s, rad/s, rad/s x6] and the step's status."""

    command: np.ndarray
    status: IDKCStatus


class HTIDKC:
    """The HTIDKC velocity controller.

    Args:
        config: controller parameters (defaults: REFERENCE.md).
        robot: robot model; built from the UR10 URDF by default.
        codegen: compile the CasADi kinematics to C (cached) or interpret them.

    ``step(t, x, tasks)`` returns the joint-velocity command for the measured state x = [q, v] (18) and
    the task window (highest priority first; :class:`EEPositionTask` / :class:`BasePositionTask`).
    """

    KINDS: Mapping[str, type[TrackingTask]] = MappingProxyType(
        {cls.kind: cls for cls in (EEPositionTask, BasePositionTask)})
    """Task kinds the controller linearises (those with a gain in :class:`HTIDKCConfig`), and their task types."""

    def __init__(self, config: HTIDKCConfig | None = None, robot: RobotModel | None = None,
                 codegen: CodegenSettings | None = None) -> None:
        self.config = config or HTIDKCConfig()
        self.robot = robot or RobotModel(self.config.limits)
        collision = CollisionModel() if self.config.self_collision else None
        self.kinematics = IDKCKinematics(self.robot, collision, codegen or CodegenSettings(), self.KINDS)
        self.cascade = CascadedQP(self.config.regularisation, self.config.constraint_regularisation, self.config.qp)
        self._qdot_prev: np.ndarray | None = None
        self.last_levels: list[LevelSolution] = []
        """Cascade levels solved in the last step (for inspection and tests)."""

    def reset(self) -> None:
        """Forget the previous command; the next step takes the measured velocity as q̇_prev. The QP solvers
        forget their earlier solves too (a run after a reset depends on its own data only)."""
        self._qdot_prev = None
        self.cascade.reset()

    # ----------------------------------------------------------------------------------------------
    def _check_inputs(self, t: float, x: object, tasks: Sequence[TrackingTask]) -> np.ndarray:
        if not np.isfinite(t):
            raise InputError(f"control time t must be finite, got {t}")
        x = as_finite_array(x, (NX,), "measured state x")
        if not tasks:
            raise InputError("the task window is empty; give at least one task")
        for task in tasks:
            if task.kind not in self.KINDS:
                raise ConfigError(f"task kind {task.kind!r} unknown; known kinds: {sorted(self.KINDS)}")
        return x

    def linearise(self, t: float, task: TrackingTask, sample: KinematicsSample) -> EqualityRows:
        """J q̇ = -κ (f(q) - r(t)) + ṙ(t) for one task at the configuration ``sample`` was evaluated at."""
        point, jacobian = sample.points[task.kind], sample.jacobians[task.kind]
        r = as_finite_array(task.reference.at(t), (task.dim,), f"reference of task {task.name!r}")
        r_dot = as_finite_array(reference_rate(task.reference, t), (task.dim,), f"reference rate of {task.name!r}")
        error = point - r
        return EqualityRows(task.name, jacobian, -self.config.gain(task.kind) * error + r_dot,
                            float(np.linalg.norm(error)))

    def step(self, t: float, x: object, tasks: Sequence[TrackingTask]) -> IDKCStep:
        """One control step at time ``t`` [s] from the measured state ``x`` for the window ``tasks``."""
        x = self._check_inputs(t, x, tasks)
        q = x[:NQ]
        qdot_prev = x[NQ:] if self._qdot_prev is None else self._qdot_prev
        t0 = time.perf_counter()
        sample = self.kinematics.evaluate(q)
        rows = constraint_rows(q, qdot_prev, sample, self.config, self.kinematics.distance_jacobian_mask)
        equalities = [self.linearise(t, task, sample) for task in tasks]
        t1 = time.perf_counter()
        solved, message = self._solve_cascade(rows, equalities)
        t2 = time.perf_counter()
        timings = Timings(linearise=t1 - t0, qp=t2 - t1)
        if len(solved) >= 2:
            command = solved[-1].qdot.copy()
            fallback = "level_failed" if message else None
        else:
            command = self._braking_command(qdot_prev)
            fallback = "stop"
            message = message or "constraint level solved but no task level"
        if not np.all(np.isfinite(command)):  # cannot happen for finite QP solutions; last line of defence
            command, fallback = self._braking_command(qdot_prev), "stop"
        if fallback is not None:
            log.warning("HTIDKC at t=%.3f s: %s; fallback %s", t, message, fallback)
        self._qdot_prev = command
        self.last_levels = solved
        levels = self._level_statuses(command, rows, equalities, solved)
        return IDKCStep(command, IDKCStatus(t, levels, timings, fallback, message))

    def _solve_cascade(self, rows: InequalityRows,
                       equalities: list[EqualityRows]) -> tuple[list[LevelSolution], str]:
        """Solve the levels in order; stop at the first failure and say where it happened."""
        solved: list[LevelSolution] = []
        try:
            constraint = self.cascade.solve_constraints(rows)
            solved.append(constraint)
            above: list[tuple[EqualityRows, np.ndarray]] = []
            for eq in equalities:
                level = self.cascade.solve_task(eq, above, rows, constraint.slack)
                solved.append(level)
                above.append((eq, level.slack))
        except SolverError as exc:
            name = CONSTRAINT_LEVEL if not solved else equalities[len(solved) - 1].name
            return solved, f"level {len(solved) + 1} ({name}) failed: {exc}"
        return solved, ""

    def _braking_command(self, qdot_prev: np.ndarray) -> np.ndarray:
        """Slow every joint toward rest as fast as the acceleration bound allows, within the velocity bound."""
        lim = self.config.limits
        step = np.clip(qdot_prev, -lim.a_max * self.config.dt, lim.a_max * self.config.dt)
        return np.clip(qdot_prev - step, -lim.v_max, lim.v_max)

    @staticmethod
    def _level_statuses(command: np.ndarray, rows: InequalityRows, equalities: list[EqualityRows],
                        solved: list[LevelSolution]) -> tuple[IDKCLevelStatus, ...]:
        violation = np.maximum(rows.matrix @ command - rows.bound, 0.0)
        residuals = [float(np.linalg.norm(violation))]
        residuals += [float(np.linalg.norm(eq.jacobian @ command - eq.rhs)) for eq in equalities]
        names = [CONSTRAINT_LEVEL] + [eq.name for eq in equalities]
        errors = [float("nan")] + [eq.error for eq in equalities]
        out = []
        for i, (name, residual, error) in enumerate(zip(names, residuals, errors, strict=True)):
            ok = i < len(solved)
            slack = float(np.linalg.norm(solved[i].slack)) if ok else float("nan")
            out.append(IDKCLevelStatus(name, slack, residual, error, solved[i].iterations if ok else 0, ok))
        return tuple(out)
