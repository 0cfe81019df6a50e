"""Controller configuration: one typed, validated object (defaults: the authors' parameters)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from htmpc.errors import ConfigError
from htmpc.lexform import BOX, LEX_FORMS, LexForm
from htmpc.params import EffortWeights, RobotLimits, SoftConstraintParams

DEFAULT_TASK_WEIGHTS = (1.0, 10.0)
"""(Q, P) of a tracking task unless it says otherwise (the defaults of :class:`htmpc.tasks.TrackingTask`)."""


@dataclass(frozen=True)
class LineSearchParams:
    """Backtracking line search: step t in {1, beta, beta^2, ...}, Armijo coefficient ``alpha``."""

    beta: float = 0.5
    alpha: float = 0.05
    max_backtracks: int = 10

    def __post_init__(self) -> None:
        if not (0 < self.beta < 1 and 0 < self.alpha < 1 and self.max_backtracks >= 0):
            raise ConfigError(f"LineSearchParams out of range: {self}")


QPBackend = Literal["clarabel", "daqp"]
QP_BACKENDS: tuple[QPBackend, ...] = ("clarabel", "daqp")


@dataclass(frozen=True)
class QPSettings:
    """Settings of a QP backend (Clarabel interior point unless told; :class:`HTMPCConfig` picks DAQP condensed).

    Attributes:
        backend: ``clarabel`` (sparse interior point) or ``daqp`` (dense dual active set, warm-started from
            the previous step's active set; needs the ``daqp`` package).
        condense: eliminate the states with the (constant, exact) dynamics rows and solve the QP in the
            inputs only (90 variables instead of 288). The controller generates the condensed QP in its
            compiled level functions (:class:`htmpc.stmpc.LevelProblem`, ``condensed``); a QP built
            elsewhere is condensed at solve time by :class:`htmpc.qp.CondensedSolver`.
        tolerance: the backend's feasibility / optimality tolerance.
        max_iter: Clarabel's iteration limit (DAQP's active-set iteration limit is ``100 max_iter``).
    """

    backend: QPBackend = "clarabel"
    condense: bool = False
    tolerance: float = 1e-6
    max_iter: int = 100

    def __post_init__(self) -> None:
        if self.backend not in QP_BACKENDS:
            raise ConfigError(f"unknown QP backend {self.backend!r}; known: {list(QP_BACKENDS)}")
        if not (self.tolerance > 0 and self.max_iter >= 1):
            raise ConfigError(f"QPSettings out of range: {self}")

    @property
    def label(self) -> str:
        """``backend`` with ``+condensed`` when condensing, e.g. ``daqp+condensed``."""
        return self.backend + ("+condensed" if self.condense else "")

    @classmethod
    def from_label(cls, label: str) -> QPSettings:
        """The settings of a :attr:`label`: ``clarabel``, ``daqp``, either with ``+condensed``."""
        backend, _, rest = str(label).partition("+")
        if backend not in QP_BACKENDS or rest not in ("", "condensed"):
            raise ConfigError(f"QP backend {label!r} unknown; give one of {list(QP_BACKENDS)}, optionally "
                              "with +condensed (e.g. daqp+condensed)")
        return cls(backend=backend, condense=rest == "condensed")  # type: ignore[arg-type]


@dataclass(frozen=True)
class HTMPCConfig:
    """All parameters of the HTMPC controller.

    Attributes:
        horizon: N, prediction steps.
        dt: discretisation step [s].
        lex_form: lexicographic constraint formulation (:mod:`htmpc.lexform`): ``BOX`` |e_k,p| <= |e*_k,p|
            (proposed); the cost-value baseline either per stage, ``COST_STAGE`` J_i,k <= J*_i,k for every k (the
            authors' code, REFERENCE.md "Random square-wave tests"), or on the total, ``COST_TOTAL`` J_i <= J_i*
            (the paper's equation). By name: :func:`htmpc.lexform.lex_form_named`.
        lex_tolerance: delta_i, allowed violation of each higher level's lexicographic constraint in
            the line-search acceptance test [m for ``box``, cost units for the cost forms]; one value for
            every level, or one per level (highest priority first; the last applies to deeper levels).
        max_iter: SQP iterations per task per control step (MAX_ITER).
        hessian_regularisation: added to the Gauss-Newton Hessian diagonal.
    """

    horizon: int = 10
    dt: float = 0.1
    lex_form: LexForm = BOX
    lex_tolerance: float | tuple[float, ...] = 0.01
    max_iter: int = 1
    hessian_regularisation: float = 1e-6
    line_search: LineSearchParams = field(default_factory=LineSearchParams)
    qp: QPSettings = field(default_factory=lambda: QPSettings(backend="daqp", condense=True))
    """QP backend: DAQP on the condensed QP, the fastest in ``htmpc bench`` with the same steps as Clarabel
    (``QPSettings()``, still available; the HTIDKC baseline keeps it)."""
    limits: RobotLimits = field(default_factory=RobotLimits)
    effort: EffortWeights = field(default_factory=EffortWeights)
    soft: SoftConstraintParams = field(default_factory=SoftConstraintParams)
    weighted_sum: bool = False
    """Baseline: one MPC minimising the sum of all tasks' costs instead of the hierarchy."""
    max_fallback_steps: int = 5
    """Consecutive failed steps served from the shifted previous plan before commanding a stop."""
    task_weights: tuple[tuple[str, float, float], ...] = ()
    """(kind, Q, P) per task kind: the weights a task of that kind gets when it carries the task defaults
    (Q 1, P 10; :class:`htmpc.tasks.TrackingTask`). A task's own weights are scaled by the same factors
    (Q / 1, P / 10), so a task tuned relative to the defaults (e.g. EE x10) keeps its ratio. Kinds not
    listed keep their task's weights. Set by a parameter set (:mod:`htmpc.paramsets`)."""
    params_name: str = "published"
    """Which parameter set this configuration came from (for summaries and reports)."""

    def task_weight_scale(self, kind: str) -> tuple[float, float]:
        """(Q, P) factors applied to the weights of a task of ``kind``."""
        for name, stage, terminal in self.task_weights:
            if name == kind:
                return stage / DEFAULT_TASK_WEIGHTS[0], terminal / DEFAULT_TASK_WEIGHTS[1]
        return 1.0, 1.0

    def tolerance(self, level: int) -> float:
        """delta of the lexicographic constraint contributed by ``level`` (1-based)."""
        if isinstance(self.lex_tolerance, tuple):
            return float(self.lex_tolerance[min(level, len(self.lex_tolerance)) - 1])
        return float(self.lex_tolerance)

    def __post_init__(self) -> None:
        if not (isinstance(self.horizon, int) and self.horizon >= 1):
            raise ConfigError(f"horizon must be an integer >= 1, got {self.horizon!r}")
        if not self.dt > 0:
            raise ConfigError(f"dt must be > 0 s, got {self.dt}")
        if not isinstance(self.lex_form, LexForm):
            raise ConfigError(f"lex_form must be a form of htmpc.lexform (by name, lex_form_named: "
                              f"{list(LEX_FORMS)}), got {self.lex_form!r}")
        tolerances = self.lex_tolerance if isinstance(self.lex_tolerance, tuple) else (self.lex_tolerance,)
        if not tolerances or not all(isinstance(d, int | float) and d >= 0 for d in tolerances):
            raise ConfigError(f"lex_tolerance must be a number >= 0 or a non-empty tuple of them, got "
                              f"{self.lex_tolerance!r}")
        if not (isinstance(self.max_iter, int) and self.max_iter >= 1):
            raise ConfigError(f"max_iter must be an integer >= 1, got {self.max_iter!r}")
        if not self.hessian_regularisation >= 0:
            raise ConfigError("hessian_regularisation must be >= 0")
        for entry in self.task_weights:
            if not (len(entry) == 3 and isinstance(entry[0], str) and all(
                    isinstance(w, int | float) and w >= 0 for w in entry[1:])):
                raise ConfigError(f"task_weights: expected (kind, Q >= 0, P >= 0) entries, got {entry!r}")
        if self.max_fallback_steps < 0:
            raise ConfigError("max_fallback_steps must be >= 0")
