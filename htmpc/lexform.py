"""The lexicographic constraint's forms, one type each: what a higher level i leaves for the levels below.

Each form gives, for the STMPC of a lower level, the QP rows linearised at the iterate z (:meth:`LexForm.rows`,
with the bound as parameters of :meth:`LexForm.parameter_size` entries, filled by :meth:`LexForm.parameters`),
and the line search's violation of a trial point (:meth:`LexForm.violation`):

  box        (proposed):            -|e*_i,kp| <= e_i,kp + J_i,kp dz <= |e*_i,kp|, k = 1..N
  cost_stage (baseline, authors'):   J_i,k + grad J_i,k . dz <= J*_i,k, one row per stage k = 1..N
  cost_total (baseline, paper eq.):  J_i + grad J_i . dz <= J_i*, one row on the task's total cost

with J_i,k = 1/2 |sqrt(W_k) e_i,k|^2 (W_N = P). Stage 0 is fixed by x_0 and gets no row. The tolerance delta
enters only the line-search acceptance test (:mod:`htmpc.sqp`), not these rows. A form is chosen by its
name where people write it (parameter sets, ``--lex-form``) through :func:`lex_form_named`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from htmpc.errors import ConfigError


@dataclass(frozen=True)
class LexBound:
    """What level i leaves for the levels below: its optimal errors e*_i (N+1, s) and cost J*_i, and the
    tolerance delta_i the line search allows beyond them (None: the configuration's for that level)."""

    errors: np.ndarray
    cost: float
    sqrt_weights: np.ndarray
    tolerance: float | None = None

    @property
    def stage_costs(self) -> np.ndarray:
        """J*_i,k = 1/2 |sqrt(W_k) e*_i,k|^2 for k = 1..N (the per-stage cost bounds)."""
        return stage_costs(self.errors, self.sqrt_weights)


def stage_costs(errors: np.ndarray, sqrt_weights: np.ndarray) -> np.ndarray:
    """1/2 |sqrt(W_k) e_k|^2 for k = 1..N of residuals ``errors`` (N+1, s) and k-major ``sqrt_weights``."""
    weighted = sqrt_weights.reshape(errors.shape) * errors
    return 0.5 * np.sum(weighted[1:] ** 2, axis=1)


@dataclass(frozen=True)
class LexForm(ABC):
    """One formulation of the lexicographic constraint (the forms have no settings: a value is its type)."""

    name: ClassVar[str]

    @abstractmethod
    def parameter_size(self, dim: int, horizon: int) -> int:
        """Entries of the bound in a level's parameter vector for a task of ``dim`` components."""

    @abstractmethod
    def rows(self, z: Any, errors: Any, sqrt_weights: Any, bound: Any, dim: int,
             horizon: int) -> tuple[list[Any], list[Any]]:
        """The linearised rows ``A dz <= b`` as CasADi expressions in ``z``: (A blocks, b blocks), from the task's
        residuals ``errors`` (k-major, (N+1) dim), its sqrt weights and the bound's parameters ``bound``."""

    @abstractmethod
    def parameters(self, bound: LexBound) -> np.ndarray | float:
        """The bound's values in a level's parameter vector (see :meth:`parameter_size`)."""

    @abstractmethod
    def violation(self, errors: np.ndarray, bound: LexBound) -> float:
        """How far the residuals ``errors`` (N+1, s) of a trial point exceed ``bound`` (<= 0: within it)."""

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class BoxForm(LexForm):
    """|e_i,kp| <= |e*_i,kp| for every stage k >= 1 and component p (the proposed form)."""

    name: ClassVar[str] = "box"

    def parameter_size(self, dim: int, horizon: int) -> int:
        return dim * horizon

    def rows(self, z: Any, errors: Any, sqrt_weights: Any, bound: Any, dim: int,
             horizon: int) -> tuple[list[Any], list[Any]]:
        e_future = errors[dim:]  # k = 1..N; e_0 is fixed by x_0
        jac = ca.jacobian(e_future, z)
        return [jac, -jac], [bound - e_future, bound + e_future]

    def parameters(self, bound: LexBound) -> np.ndarray | float:
        return np.abs(bound.errors[1:]).ravel()

    def violation(self, errors: np.ndarray, bound: LexBound) -> float:
        return float(np.max(np.abs(errors[1:]) - np.abs(bound.errors[1:])))


@dataclass(frozen=True)
class CostStageForm(LexForm):
    """J_i,k <= J*_i,k for every stage k >= 1 (the authors' cost-value baseline, one row per stage)."""

    name: ClassVar[str] = "cost_stage"

    def parameter_size(self, dim: int, horizon: int) -> int:
        return horizon

    def rows(self, z: Any, errors: Any, sqrt_weights: Any, bound: Any, dim: int,
             horizon: int) -> tuple[list[Any], list[Any]]:
        d = dim
        stage = ca.vertcat(*[0.5 * ca.sumsqr(sqrt_weights[k * d : (k + 1) * d] * errors[k * d : (k + 1) * d])
                             for k in range(1, horizon + 1)])
        return [ca.jacobian(stage, z)], [bound - stage]

    def parameters(self, bound: LexBound) -> np.ndarray | float:
        return bound.stage_costs

    def violation(self, errors: np.ndarray, bound: LexBound) -> float:
        return float(np.max(stage_costs(errors, bound.sqrt_weights) - bound.stage_costs))


@dataclass(frozen=True)
class CostTotalForm(LexForm):
    """J_i <= J_i* on the task's total cost over the horizon (the paper's equation)."""

    name: ClassVar[str] = "cost_total"

    def parameter_size(self, dim: int, horizon: int) -> int:
        return 1

    def rows(self, z: Any, errors: Any, sqrt_weights: Any, bound: Any, dim: int,
             horizon: int) -> tuple[list[Any], list[Any]]:
        cost = 0.5 * ca.sumsqr(sqrt_weights * errors)
        return [ca.jacobian(cost, z)], [bound - cost]

    def parameters(self, bound: LexBound) -> np.ndarray | float:
        return bound.cost

    def violation(self, errors: np.ndarray, bound: LexBound) -> float:
        return 0.5 * float(np.sum((bound.sqrt_weights * errors.ravel()) ** 2)) - bound.cost


BOX, COST_STAGE, COST_TOTAL = BoxForm(), CostStageForm(), CostTotalForm()
LEX_FORMS: dict[str, LexForm] = {form.name: form for form in (BOX, COST_STAGE, COST_TOTAL)}
"""Every form by the name people write (parameter sets, ``--lex-form``, summaries)."""


def lex_form_named(name: str) -> LexForm:
    """The form called ``name``; a :class:`ConfigError` naming the valid ones otherwise."""
    form = LEX_FORMS.get(name) if isinstance(name, str) else None
    if form is None:
        raise ConfigError(f"lex_form must be one of {list(LEX_FORMS)}, got {name!r}")
    return form


__all__ = ["BOX", "COST_STAGE", "COST_TOTAL", "LEX_FORMS", "BoxForm", "CostStageForm", "CostTotalForm", "LexBound",
           "LexForm", "lex_form_named", "stage_costs"]
