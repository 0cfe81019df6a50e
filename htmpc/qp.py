"""QP backends behind one small interface.

The SQP builds, once per level structure, a solver for QPs of fixed sparsity

    min 1/2 dz' P dz + q' dz   s.t.  A dz + s = b,  s in {0}^n_eq x R+^n_ineq

and then only passes new nonzero values. Clarabel (interior point, sparse LDL) keeps its solver object and
``update()``s it instead of rebuilding it every step. DAQP (dense dual active set) keeps one workspace per
structure too, and each solve starts from the previous solve's active set. :class:`CondensedSolver` is a
transformation in front of either: it eliminates the variables fixed by the (constant) equality rows, here
the states by the exact dynamics, and hands the backend a dense QP in the remaining ones, the inputs
(90 variables instead of 288). The controller does not need it: its condensed levels' compiled functions
give the QP in the inputs directly (dz = S du, :func:`htmpc.stmpc.input_map`), which saves the condensing's
dozen numpy calls per level; ``CondensedSolver`` stays for QPs built elsewhere and as the check of that
generated form (tests/test_qp_backends.py).

The controller uses DAQP on the condensed QP (``HTMPCConfig.qp``): in ``htmpc bench`` it gives Clarabel's
steps (same merits to ~1e-5, tests/test_qp_backends.py) in about half the time per control step; DAQP on
the full QP is slower than Clarabel (its 198 equality rows enter its working set one by one), and
condensing does not pay with Clarabel (the dense 90 x 90 Hessian costs its sparse factorisation more than
the 288-variable banded one). ``QPSettings()`` (Clarabel, full) is still the reference and HTIDKC's solver.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import clarabel
import numpy as np
import scipy.linalg as sla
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

    @property
    def ready(self) -> bool:
        """Whether the one-off set-up (done by the first solve) is done."""
        return True

    def reset(self) -> None:  # noqa: B027  (a no-op for backends that keep nothing between solves)
        """Forget what earlier solves left behind (warm start, data scaling), so that the next solve, and so
        a closed-loop run after it, depends on its own data only."""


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

    @property
    def ready(self) -> bool:
        return self._solver is not None

    def reset(self) -> None:
        # update() keeps the equilibration computed from the first problem's data: rebuild at the next solve.
        self._solver = None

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


def _entries(pattern: Pattern) -> tuple[np.ndarray, np.ndarray]:
    """(row, column) of every structural nonzero of a CSC pattern, in storage order."""
    rows, colptr, _ = pattern
    return np.asarray(rows, dtype=np.int64), np.repeat(np.arange(len(colptr) - 1), np.diff(colptr))


def daqp_available() -> bool:
    """Whether the ``daqp`` package can be imported."""
    try:
        import daqp  # noqa: F401, PLC0415
    except ImportError:
        return False
    return True


_potrf, _trtrs = sla.lapack.get_lapack_funcs(("potrf", "trtrs"), dtype=np.float64)
_DAQP_INF = 1e30
_DAQP_EQUALITY = 5  # sense flags: active (1) + immutable (4)


class DAQPSolver(QPSolver):
    """DAQP on the dense QP ``min 1/2 x'Hx + f'x, A x <= b`` (the first ``n_eq`` rows with equality).

    DAQP works on the least-distance form of the QP: with H = R'R (Cholesky) and v = R x + R^-T f, it is
    ``min 1/2 |v|^2, M v <= b + M R^-T f`` with M = A R^-1. The transformation is done here with LAPACK, so
    DAQP sees the constant identity Hessian; its own (unblocked) refactorisation of a changed H costs more
    than the whole solve. One ``daqp.Model`` per structure: set up on the first call, then ``update()``d;
    it keeps the previous solve's active set, so each solve is warm-started from it (``reset()`` forgets
    it). H must be positive definite (the Gauss-Newton Hessian plus its regularisation is). A QP without
    constraint rows is solved by the Cholesky factor alone.
    """

    _ACCEPTED = (1, 2)  # optimal, soft optimal

    def __init__(self, p_pattern: Pattern, a_pattern: Pattern, n_eq: int, settings: QPSettings) -> None:
        super().__init__(p_pattern, a_pattern, n_eq, settings)
        try:
            import daqp  # noqa: PLC0415  (optional dependency)
        except ImportError as exc:
            raise ConfigError("QP backend 'daqp' needs the daqp package (pip install daqp)") from exc
        self._daqp = daqp
        n = p_pattern[2][1]
        m = a_pattern[2][0]
        self._n, self._m = n, m
        self._p_rows, self._p_cols = _entries(p_pattern)
        self._a_rows, self._a_cols = _entries(a_pattern)
        self._h = np.zeros((n, n), order="F")
        self._a = np.zeros((m, n))
        self._lower = np.full(m, -_DAQP_INF)
        self._upper = np.zeros(m)
        self._sense = np.zeros(m, dtype=np.intc)
        self._sense[:n_eq] = _DAQP_EQUALITY
        self._zero_f = np.zeros(n)
        self._model: object | None = None

    @property
    def ready(self) -> bool:
        return self._model is not None or self._m == 0

    def reset(self) -> None:
        self._model = None

    def solve(self, p_nz: np.ndarray, q: np.ndarray, a_nz: np.ndarray, b: np.ndarray) -> QPResult:
        h = self._h
        h[self._p_rows, self._p_cols] = p_nz  # the upper triangle is all that the factorisation reads
        self._a[self._a_rows, self._a_cols] = a_nz
        return self.solve_dense(h, q, self._a, b)

    def solve_dense(self, h: np.ndarray, f: np.ndarray, a: np.ndarray, b: np.ndarray) -> QPResult:
        """Solve with ``h`` (its upper triangle is read) and the dense ``a`` directly."""
        r, info = _potrf(h, lower=0, clean=0, overwrite_a=0)
        if info != 0:
            raise SolverError(f"QP Hessian not positive definite (Cholesky info {info})", status="daqp_hessian")
        w, _ = _trtrs(r, f, lower=0, trans=1)  # R^-T f
        if self._m == 0:
            x, _ = _trtrs(r, -w, lower=0, trans=0)
            return self._checked(x, 1, 0)
        mt, _ = _trtrs(r, a.T, lower=0, trans=1)  # (A R^-1)' = R^-T A'
        m_mat = np.ascontiguousarray(mt.T)
        upper = self._upper
        np.add(b, m_mat @ w, out=upper)
        lower = self._lower
        lower[: self.n_eq] = upper[: self.n_eq]
        model: Any = self._model
        if model is None:
            model = self._daqp.Model()
            model.settings = {"primal_tol": self.settings.tolerance, "iter_limit": 100 * self.settings.max_iter}
            flag, _ = model.setup(np.eye(self._n), self._zero_f, m_mat, upper, lower, self._sense)
            if flag < 0:
                raise SolverError(f"QP not solved: DAQP setup exit flag {flag}", status=f"daqp{flag}")
            self._model = model
        else:
            model.update(A=m_mat, bupper=upper, blower=lower)
        v, _, flag, info = model.solve()
        if flag not in self._ACCEPTED:
            self._model = None  # a failed solve leaves no warm start behind
            raise SolverError(f"QP not solved: DAQP exit flag {flag}", status=f"daqp{flag}")
        x, _ = _trtrs(r, np.asarray(v, dtype=float) - w, lower=0, trans=0)
        return self._checked(x, flag, int(info["iterations"]))

    @staticmethod
    def _checked(x: np.ndarray, flag: int, iterations: int) -> QPResult:
        if not np.all(np.isfinite(x)):
            raise SolverError("QP returned a non-finite step", status=f"daqp{flag}")
        return QPResult(x=x, status="Solved", iterations=iterations)


class CondensedSolver(QPSolver):
    """The QP with the first ``n_eq`` variables eliminated by the ``n_eq`` equality rows, solved by an inner
    backend in the remaining variables.

    With the variables split as z = [x, u] and the equality rows E_x x + E_u u = b_e (E_x square and
    invertible: the dynamics rows of the states), x = T u + t with T = -E_x^-1 E_u and t = E_x^-1 b_e, and the
    QP becomes ``min 1/2 u'(T'P_xx T + T'P_xu + P_ux T + P_uu)u + (...)'u, (A_x T + A_u) u <= b - A_x t``, dense
    in u. T is built once, from the equality rows' values of the first solve; they are checked at every
    solve (constant in this problem) and T is rebuilt if they ever change.
    """

    def __init__(self, p_pattern: Pattern, a_pattern: Pattern, n_eq: int, settings: QPSettings) -> None:
        super().__init__(p_pattern, a_pattern, n_eq, settings)
        nz = p_pattern[2][1]
        ne, nu, mi = n_eq, nz - n_eq, self.n_ineq
        if ne == 0 or nu <= 0:
            raise ConfigError(f"cannot condense a QP with {ne} equality rows and {nz} variables")
        self._ne, self._nu = ne, nu
        pr, pc = _entries(p_pattern)
        ar, ac = _entries(a_pattern)
        # P upper triangle: blocks xx (mirrored into a full symmetric CSR), xu, uu (scattered into H).
        xx = (pc < ne)
        self._pxx, self._pxx_map = _symmetric_csr(pr[xx], pc[xx], np.flatnonzero(xx), ne)
        xu = (pr < ne) & (pc >= ne)
        self._pxu, self._pxu_map = _csr(pr[xu], pc[xu] - ne, np.flatnonzero(xu), (ne, nu))
        uu = np.flatnonzero(pr >= ne)
        r, c = pr[uu] - ne, pc[uu] - ne
        off = r != c
        self._uu = uu
        self._uu_flat = r * nu + c
        self._uu_mirror, self._uu_mirror_flat = uu[off], c[off] * nu + r[off]
        # A: equality rows (x and u parts), inequality rows on x (sparse) and on u (scattered into G).
        self._eq = np.flatnonzero(ar < ne)
        self._eq_values: np.ndarray | None = None
        ix = np.flatnonzero((ar >= ne) & (ac < ne))
        self._ax, self._ax_map = _csr(ar[ix] - ne, ac[ix], ix, (mi, ne))
        iu = np.flatnonzero((ar >= ne) & (ac >= ne))
        self._au, self._au_flat = iu, (ar[iu] - ne) * nu + (ac[iu] - ne)
        self._eq_rows, self._eq_cols = ar[self._eq], ac[self._eq]
        self._t = np.zeros((ne, nu))
        self._lu: tuple[np.ndarray, np.ndarray] | None = None
        self._t_sparse_t = sp.csr_matrix((nu, ne))
        self._h = np.zeros((nu, nu))
        self._g = np.zeros((mi, nu))
        self._x = np.zeros(nz)
        self._inner = _dense_backend(nu, mi, settings)

    @property
    def ready(self) -> bool:
        return self._eq_values is not None and self._inner.ready

    def reset(self) -> None:
        self._inner.reset()

    def _build(self, a_nz: np.ndarray) -> None:
        ne = self._ne
        a_eq = np.zeros((ne, ne + self._nu))
        a_eq[self._eq_rows, self._eq_cols] = a_nz[self._eq]
        try:
            lu = sla.lu_factor(a_eq[:, :ne], check_finite=True)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise SolverError(f"cannot condense: equality rows not invertible in the eliminated variables ({exc})",
                              status="condense") from exc
        if np.min(np.abs(np.diag(lu[0]))) < 1e-12:
            raise SolverError("cannot condense: the equality rows are singular in the eliminated variables",
                              status="condense")
        self._lu = lu
        self._t[:] = -sla.lu_solve(lu, a_eq[:, ne:])
        self._t[np.abs(self._t) < 1e-14 * max(1.0, float(np.max(np.abs(self._t))))] = 0.0
        self._t_sparse_t = sp.csr_matrix(self._t.T)  # T is mostly zeros (x_k depends on u_0..u_k-1 only)
        self._eq_values = a_nz[self._eq].copy()

    def solve(self, p_nz: np.ndarray, q: np.ndarray, a_nz: np.ndarray, b: np.ndarray) -> QPResult:
        ne = self._ne
        if self._eq_values is None or not np.array_equal(a_nz[self._eq], self._eq_values):
            self._build(a_nz)
        t_mat = self._t
        pxx = self._pxx
        pxx.data[:] = p_nz[self._pxx_map]
        pxx_t = pxx @ t_mat
        h = self._h
        h[:] = self._t_sparse_t @ pxx_t
        h_flat = h.reshape(-1)
        h_flat[self._uu_flat] += p_nz[self._uu]
        h_flat[self._uu_mirror_flat] += p_nz[self._uu_mirror]
        f = t_mat.T @ q[:ne] + q[ne:]
        if self._pxu_map.size:
            self._pxu.data[:] = p_nz[self._pxu_map]
            cross = t_mat.T @ self._pxu
            h += cross + cross.T
        b_eq = b[:ne]
        shift = None
        if np.any(b_eq):
            assert self._lu is not None
            shift = sla.lu_solve(self._lu, b_eq)
            f += t_mat.T @ (pxx @ shift)
            if self._pxu_map.size:
                f += self._pxu.T @ shift
        g = self._g
        h_in = b[ne:].copy()
        if g.shape[0]:
            ax = self._ax
            ax.data[:] = a_nz[self._ax_map]
            np.copyto(g, ax @ t_mat)
            g.reshape(-1)[self._au_flat] += a_nz[self._au]
            if shift is not None:
                h_in -= ax @ shift
        result = self._inner.solve_dense(h, f, g, h_in)
        x = self._x
        x[ne:] = result.x
        x[:ne] = t_mat @ result.x
        if shift is not None:
            x[:ne] += shift
        return QPResult(x=x.copy(), status=result.status, iterations=result.iterations)


def _csr(rows: np.ndarray, cols: np.ndarray, source: np.ndarray, shape: tuple[int, int]) -> tuple[sp.csr_matrix,
                                                                                                  np.ndarray]:
    """A CSR matrix of the given entries and, per stored value, the index of its source nonzero."""
    mat = sp.csr_matrix((source.astype(float) + 1.0, (rows, cols)), shape=shape)
    mat.sort_indices()
    index = np.rint(mat.data).astype(np.int64) - 1
    mat.data[:] = 0.0
    return mat, index


def _symmetric_csr(rows: np.ndarray, cols: np.ndarray, source: np.ndarray, n: int) -> tuple[sp.csr_matrix,
                                                                                             np.ndarray]:
    off = rows != cols
    return _csr(np.concatenate([rows, cols[off]]), np.concatenate([cols, rows[off]]),
                np.concatenate([source, source[off]]), (n, n))


def _dense_backend(n: int, m: int, settings: QPSettings) -> DAQPSolver | _DenseClarabel:
    empty: Pattern = (np.zeros(0, dtype=np.int64), np.zeros(n + 1, dtype=np.int64), (n, n))
    a_empty: Pattern = (np.zeros(0, dtype=np.int64), np.zeros(n + 1, dtype=np.int64), (m, n))
    if settings.backend == "daqp":
        return DAQPSolver(empty, a_empty, 0, settings)
    return _DenseClarabel(n, m, settings)


class _DenseClarabel:
    """Clarabel on a dense QP (upper triangle of H and all of A as fixed dense patterns)."""

    def __init__(self, n: int, m: int, settings: QPSettings) -> None:
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))  # column-major: CSC storage order
        self._p_rows, self._p_cols = rows[order], cols[order]
        p_colptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])
        a_rows = np.tile(np.arange(m), n)
        a_colptr = np.arange(n + 1) * m
        self._solver = ClarabelSolver((self._p_rows, p_colptr, (n, n)), (a_rows, a_colptr, (m, n)), 0, settings)

    @property
    def ready(self) -> bool:
        return self._solver.ready

    def reset(self) -> None:
        self._solver.reset()

    def solve_dense(self, h: np.ndarray, f: np.ndarray, a: np.ndarray, b: np.ndarray) -> QPResult:
        return self._solver.solve(h[self._p_rows, self._p_cols], f, a.ravel(order="F"), b)


def make_qp_solver(p_pattern: Pattern, a_pattern: Pattern, n_eq: int, settings: QPSettings) -> QPSolver:
    """The QP backend named by ``settings.backend``, condensed if ``settings.condense``."""
    if settings.condense:
        return CondensedSolver(p_pattern, a_pattern, n_eq, settings)
    backends: dict[str, type[QPSolver]] = {"clarabel": ClarabelSolver, "daqp": DAQPSolver}
    if settings.backend not in backends:
        raise ConfigError(f"unknown QP backend {settings.backend!r}; known: {sorted(backends)}")
    return backends[settings.backend](p_pattern, a_pattern, n_eq, settings)
