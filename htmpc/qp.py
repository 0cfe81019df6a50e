"""QP backends behind one small interface.

The SQP builds, once per level structure, a solver for QPs of fixed sparsity

    min 1/2 dz' P dz + q' dz   s.t.  A dz + s = b,  s in {0}^n_eq x R+^n_ineq

and then only passes new nonzero values. Clarabel (interior point, sparse LDL) is the default; its
solver object is kept and updated with ``update()`` instead of being rebuilt every step.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from htmpc.config import QPSettings
from htmpc.errors import ConfigError, SolverError

Pattern = tuple[np.ndarray, np.ndarray, tuple[int, int]]
"""CSC structure: (row indices, column pointers, shape)."""


@dataclass(frozen=True)
class QPResult:
    """Solution of one QP: the step, the solver's status and its iteration count."""

    x: np.ndarray
    status: str
    iterations: int


class QPSolver(ABC):
    """A QP solver for one fixed sparsity structure."""

    def __init__(self, p_pattern: Pattern, a_pattern: Pattern, n_eq: int, settings: QPSettings) -> None:
        self.p_pattern = p_pattern
        self.a_pattern = a_pattern
        self.n_eq = n_eq
        self.n_ineq = a_pattern[2][0] - n_eq
        self.settings = settings

    @abstractmethod
    def solve(self, p_nz: np.ndarray, q: np.ndarray, a_nz: np.ndarray, b: np.ndarray) -> QPResult:
        """Solve for the given nonzero values; raise :class:`SolverError` unless solved."""


def _matrix(pattern: Pattern, values: np.ndarray) -> sp.csc_matrix:
    rows, colptr, shape = pattern
    return sp.csc_matrix((values.copy(), rows, colptr), shape=shape)


class ClarabelSolver(QPSolver):
    """Clarabel, built on the first call and updated in place afterwards (presolve off)."""

    _ACCEPTED = ("Solved", "AlmostSolved")

    def __init__(self, p_pattern: Pattern, a_pattern: Pattern, n_eq: int, settings: QPSettings) -> None:
        super().__init__(p_pattern, a_pattern, n_eq, settings)
        s = clarabel.DefaultSettings()
        s.verbose = False
        s.presolve_enable = False  # keeps the problem structure fixed, so update() is allowed
        s.input_sparse_dropzeros = False
        s.iterative_refinement_enable = False
        s.max_iter = settings.max_iter
        s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = settings.tolerance
        s.tol_ktratio = settings.tolerance
        self._clarabel_settings = s
        cones = []
        if n_eq:
            cones.append(clarabel.ZeroConeT(n_eq))
        if self.n_ineq:
            cones.append(clarabel.NonnegativeConeT(self.n_ineq))
        self._cones = cones
        self._solver: clarabel.DefaultSolver | None = None

    def solve(self, p_nz: np.ndarray, q: np.ndarray, a_nz: np.ndarray, b: np.ndarray) -> QPResult:
        if self._solver is None:
            self._solver = clarabel.DefaultSolver(
                _matrix(self.p_pattern, p_nz), q, _matrix(self.a_pattern, a_nz), b, self._cones,
                self._clarabel_settings,
            )
        else:
            self._solver.update(P=p_nz, q=q, A=a_nz, b=b)
        result = self._solver.solve()
        status = str(result.status)
        x = np.asarray(result.x, dtype=float)
        if status not in self._ACCEPTED:
            raise SolverError(f"QP not solved: Clarabel status {status}", status=status)
        if not np.all(np.isfinite(x)):
            raise SolverError("QP returned a non-finite step", status=status)
        return QPResult(x=x, status=status, iterations=int(result.iterations))


def make_qp_solver(p_pattern: Pattern, a_pattern: Pattern, n_eq: int, settings: QPSettings) -> QPSolver:
    """The QP backend named by ``settings.backend``."""
    backends = {"clarabel": ClarabelSolver}
    if settings.backend not in backends:
        raise ConfigError(f"unknown QP backend {settings.backend!r}; known: {sorted(backends)}")
    return backends[settings.backend](p_pattern, a_pattern, n_eq, settings)
