"""The single-task MPC (STMPC) of one hierarchy level, as CasADi functions with fixed sparsity.

Level l optimises task l's tracking cost plus the effort cost and the soft-constraint barriers, subject
to the (linear, exact) dynamics, the fixed initial state and the lexicographic constraints of the
levels above. For SQP it exposes, at an iterate z:

* ``qp``: every datum of the Gauss-Newton QP in the step dz, as nonzero vectors of fixed sparsity
  (P upper triangle, q, A, b in Clarabel's form ``A dz + s = b``, s in {0}^m_eq x R+^m_in), and the
  merit and residuals at z (as ``merit``), so that a step's first point costs one call;
* ``merit``: the level's objective and the residuals e_i of every task i <= l, for the line search.

The functions are built on CasADi MX with the tracked points and collision distances as calls of their SX
functions (one copy of the kinematics in the generated code, called per stage) rather than inlined 11 times:
the inlined SX code was ~900 kB per level and ran from memory, not cache, in the control loop (26 us hot,
110 us alternating with the other levels' functions; MX: 78 / 85 us). A ``condensed`` level gives the QP in
the inputs alone: with dz = S du (S = [T; I], the states' exact response to the inputs, constant) the QP
data are S'PS, S'q and A_in S, with no equality rows.

Lexicographic constraints (i < l), linearised at z: the rows of the configured form (:mod:`htmpc.lexform`).
Their tolerance delta enters only the line-search acceptance test (see sqp.py), not these rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import casadi as ca
import numpy as np
import scipy.sparse as sp

from htmpc.barrier import relaxed_log_barrier
from htmpc.config import HTMPCConfig
from htmpc.layout import Layout, discrete_dynamics, rollout
from htmpc.lexform import LexForm
from htmpc.model.collision import CollisionModel
from htmpc.model.kinematics import Kinematics
from htmpc.params import NQ, NU, NX


@dataclass(frozen=True)
class ParamLayout:
    """Slices of a level's parameter vector p = [u_prev, (r_i, sqrt w_i) for i <= l, lex bounds, constants]."""

    u_prev: slice
    refs: tuple[slice, ...]
    sqrt_weights: tuple[slice, ...]
    lex: tuple[slice, ...]
    constants: slice
    size: int


# Numeric settings passed as parameters rather than baked into the generated code, so that one compiled
# set of functions serves every configuration with the same horizon, step and constraint structure.
_CONSTANTS: tuple[tuple[str, int], ...] = (
    ("q_lower", NQ), ("q_upper", NQ), ("v_max", NQ), ("a_max", NU), ("j_max", NU),
    ("sqrt_velocity_weight", NQ), ("sqrt_acceleration_weight", NU), ("sqrt_jerk_weight", NU),
    ("bounds_mu", 1), ("bounds_zeta", 1), ("collision_mu", 1), ("collision_zeta", 1),
    ("collision_margin", 1), ("hessian_regularisation", 1),
)
N_CONSTANTS = sum(size for _, size in _CONSTANTS)


def constants_vector(config: HTMPCConfig) -> np.ndarray:
    """The numeric settings of ``config`` in the order the level functions expect them.

    With ``soft.self_collision`` off the collision barrier weight is zero (same functions, no effect).
    """
    lim, eff, soft = config.limits, config.effort, config.soft
    values = {
        "q_lower": lim.q_lower, "q_upper": lim.q_upper, "v_max": lim.v_max, "a_max": lim.a_max,
        "j_max": lim.j_max, "sqrt_velocity_weight": np.sqrt(eff.velocity),
        "sqrt_acceleration_weight": np.sqrt(eff.acceleration), "sqrt_jerk_weight": np.sqrt(eff.jerk),
        "bounds_mu": soft.bounds.mu, "bounds_zeta": soft.bounds.zeta,
        "collision_mu": soft.collision.mu if soft.self_collision else 0.0,
        "collision_zeta": soft.collision.zeta, "collision_margin": soft.collision_margin,
        "hessian_regularisation": config.hessian_regularisation,
    }
    return np.concatenate([np.atleast_1d(np.asarray(values[name], dtype=float)) for name, _ in _CONSTANTS])


def _unpack_constants(c: ca.SX) -> dict[str, ca.SX]:
    out, pos = {}, 0
    for name, size in _CONSTANTS:
        out[name] = c[pos : pos + size]
        pos += size
    return out


def _csc(sparsity: ca.Sparsity) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """(row indices, column pointers, shape) of a CasADi sparsity, which is column-compressed too."""
    return (
        np.asarray(sparsity.row(), dtype=np.int64),
        np.asarray(sparsity.colind(), dtype=np.int64),
        (sparsity.size1(), sparsity.size2()),
    )


def _nonzeros(expr: ca.SX) -> ca.SX:
    """The structural nonzeros of ``expr`` as a dense column (no copy in the graph)."""
    return ca.sparsity_cast(expr, ca.Sparsity.dense(expr.nnz(), 1))


def _residuals(tasks: list[Any], c: dict[str, Any], v: list[Any], u: list[Any], du: list[Any]) -> Any:
    """The least-squares residuals rho: the weighted task residuals, then the effort's (velocity, acceleration,
    jerk), so that the effort cost's Gauss-Newton Hessian is exact."""
    res = list(tasks)
    for name, seq in (("sqrt_velocity_weight", v), ("sqrt_acceleration_weight", u), ("sqrt_jerk_weight", du)):
        res.extend(c[name] * s for s in seq)
    return ca.vertcat(*res)


def _barrier_groups(sym: SymbolicModel, config: HTMPCConfig, c: dict[str, Any], q: list[Any], v: list[Any],
                    u: list[Any], du: list[Any]) -> list[tuple[Any, Any, Any]]:
    """The soft constraints h >= 0 of the relaxed log barrier, (h, mu, zeta) per group: the bounds, then the
    self-collision distances when the model has pairs."""
    n = config.horizon
    bound_h = []
    for k in range(1, n + 1):
        bound_h += [q[k] - c["q_lower"], c["q_upper"] - q[k], c["v_max"] - v[k], v[k] + c["v_max"]]
    for k in range(n):
        bound_h += [c["a_max"] - u[k], u[k] + c["a_max"]]
        if config.soft.jerk_bounds:
            if config.soft.jerk_barrier == "per_step":  # the authors': h = j_max dt - du_k
                limit = c["j_max"] * config.dt
                bound_h += [limit - du[k], du[k] + limit]
            else:
                jerk = du[k] / config.dt
                bound_h += [c["j_max"] - jerk, jerk + c["j_max"]]
    groups = [(ca.vertcat(*bound_h), c["bounds_mu"], c["bounds_zeta"])]
    if sym.distances is not None:
        col_h = ca.vertcat(*[sym.distances(q[k]) - c["collision_margin"] for k in range(1, n + 1)])
        groups.append((col_h, c["collision_mu"], c["collision_zeta"]))
    return groups


def _gauss_newton(rho: Any, groups: list[tuple[Any, Any, Any]], z: Any) -> tuple[Any, Any, Any]:
    """Merit 1/2 |rho|^2 + the barriers' values, its Gauss-Newton Hessian and its gradient in ``z``."""
    merit = 0.5 * ca.sumsqr(rho)
    jac_rho = ca.jacobian(rho, z)
    hess = ca.mtimes(jac_rho.T, jac_rho)
    grad = ca.mtimes(jac_rho.T, rho)
    for h, mu, zeta in groups:
        value, d1, d2 = relaxed_log_barrier(h, mu, zeta)
        jac_h = ca.jacobian(h, z)
        scaled = ca.mtimes(ca.diag(ca.sqrt(d2)), jac_h)
        merit += ca.sum1(value)
        hess += ca.mtimes(scaled.T, scaled)
        grad += ca.mtimes(jac_h.T, d1)
    return merit, hess, grad


class SymbolicModel:
    """Symbolic pieces shared by all levels: tracked points per task kind and collision distances."""

    def __init__(self, kin: Kinematics, collision: CollisionModel, point_exprs: dict[str, ca.SX]) -> None:
        self.kin = kin
        self.points = {kind: kin.function(f"point_{kind}", expr) for kind, expr in point_exprs.items()}
        self.dims = {kind: expr.numel() for kind, expr in point_exprs.items()}
        self.n_pairs = len(collision.pairs)
        self.distances = kin.function("self_collision", collision.distances(kin)) if self.n_pairs else None


class LevelProblem:
    """CasADi functions of the STMPC at level ``len(kinds)`` for tasks of the given kinds.

    Args:
        sym: symbolic robot pieces.
        config: controller configuration (horizon, dt, limits, weights, barriers).
        kinds: task kinds of levels 1..l, e.g. ("ee", "base"); the last one is optimised here.
        lex_form: lexicographic constraint formulation for the levels above.
        weighted_sum: instead, optimise the sum of all the tasks' costs with no lexicographic
            constraints (the single-MPC baseline).
        condensed: give the QP in the inputs alone (see the module docstring).
        expression: the CasADi expression type: MX (the kinematics called per stage; compact compiled code)
            or SX (everything inlined; what an NLP solver pointed at the problem evaluates fastest).

    Besides the functions, the symbolic problem is kept (``z``, ``p``, ``merit_expr``, ``a_eq``) so
    that a general NLP solver can be pointed at exactly the same problem.
    """

    def __init__(self, sym: SymbolicModel, config: HTMPCConfig, kinds: tuple[str, ...], lex_form: LexForm,
                 weighted_sum: bool = False, condensed: bool = False, expression: Literal["MX", "SX"] = "MX"):
        xt: Any = ca.MX if expression == "MX" else ca.SX  # the stubs type SX and MX apart
        self.kinds, self.condensed, self.lex_form, self.weighted_sum = kinds, condensed, lex_form, weighted_sum
        n = config.horizon
        self.layout = lay = Layout(n)
        dims = [sym.dims[k] for k in kinds]

        z = xt.sym("z", lay.nz)
        u_prev = xt.sym("u_prev", NU)
        refs = [xt.sym(f"r{i}", d * (n + 1)) for i, d in enumerate(dims)]
        sqrt_w = [xt.sym(f"w{i}", d * (n + 1)) for i, d in enumerate(dims)]
        n_lex = 0 if weighted_sum else len(kinds) - 1
        lex_sizes = [lex_form.parameter_size(d, n) for d in dims[:n_lex]]
        lex_par = [xt.sym(f"lex{i}", s) for i, s in enumerate(lex_sizes)]
        consts = xt.sym("c", N_CONSTANTS)
        c = _unpack_constants(consts)
        params = ca.vertcat(u_prev, *refs, *sqrt_w, *lex_par, consts)
        self.params = self._param_layout(dims, lex_sizes)

        q = [z[lay.q_index(k)] for k in range(n + 1)]
        v = [z[lay.v_index(k)] for k in range(n + 1)]
        u = [z[lay.u_index(k)] for k in range(n)]
        du = [u[0] - u_prev] + [u[k] - u[k - 1] for k in range(1, n)]

        # Task residuals e_i,k = f_i(q_k) - r_i,k, stacked k-major.
        errors = [
            ca.vertcat(*[sym.points[kind](q[k]) for k in range(n + 1)]) - refs[i] for i, kind in enumerate(kinds)
        ]

        # Least-squares residuals: current task and effort (exact Hessian for the quadratic effort).
        objective_levels = range(len(kinds)) if weighted_sum else [len(kinds) - 1]
        rho = _residuals([sqrt_w[i] * errors[i] for i in objective_levels], c, v[:n], u, du)
        merit, hess, grad = _gauss_newton(rho, _barrier_groups(sym, config, c, q, v, u, du), z)
        hess += c["hessian_regularisation"] * xt.eye(lay.nz)

        # Constraints: fixed initial state and dynamics (constant), then lexicographic rows.
        a_eq, b_eq = self._dynamics_rows(lay, config.dt)
        a_rows, b_rows = [xt(ca.DM(a_eq))], [xt(ca.DM(b_eq))]
        for i in range(n_lex):
            a_lex, b_lex = lex_form.rows(z, errors[i], sqrt_w[i], lex_par[i], dims[i], n)
            a_rows += a_lex
            b_rows += b_lex
        p_upper, grad, a_mat, b_vec = self._qp_matrices(xt, hess, grad, a_rows, b_rows, config.dt)
        self.n_eq = 0 if condensed else a_eq.shape[0]
        self.n_ineq = a_mat.shape[0] - self.n_eq

        self.z, self.p, self.merit_expr, self.errors, self.a_eq = z, params, merit, errors, a_eq
        self.p_pattern = _csc(p_upper.sparsity())
        self.a_pattern = _csc(a_mat.sparsity())
        name = f"{'sum_' if weighted_sum else ''}{'_'.join(kinds)}"
        error_names = [f"e{i}" for i in range(len(kinds))]
        self.qp = ca.Function(
            f"qp{'c' if condensed else ''}_{name}", [z, params],
            [_nonzeros(p_upper), ca.densify(grad), _nonzeros(a_mat), b_vec, merit, *errors],
            ["z", "p"], ["P", "q", "A", "b", "merit", *error_names],
        )
        self.merit = ca.Function(f"merit_{name}", [z, params], [merit, *errors], ["z", "p"], ["merit", *error_names])

    def _qp_matrices(self, xt: Any, hess: Any, grad: Any, a_rows: list[Any], b_rows: list[Any],
                     dt: float) -> tuple[Any, Any, Any, Any]:
        """(P upper triangle, q, A, b) of the QP from the Gauss-Newton Hessian and gradient in z and the rows
        [dynamics, lexicographic...]: in z, or condensed, in the inputs alone with no equality rows."""
        if not self.condensed:
            return ca.triu(hess), grad, ca.vertcat(*a_rows), ca.densify(ca.vertcat(*b_rows))
        # dz = S du (the step keeps the dynamics and x_0): the QP in the inputs alone, S constant.
        lay = self.layout
        s_mat = ca.DM(input_map(lay, dt))
        p_upper = ca.triu(ca.mtimes(s_mat.T, ca.mtimes(hess, s_mat)))
        has_lex = len(a_rows) > 1
        a_in = ca.vertcat(*a_rows[1:]) if has_lex else xt(0, lay.nz)
        b_vec = ca.densify(ca.vertcat(*b_rows[1:])) if has_lex else xt(0, 1)
        return p_upper, ca.mtimes(s_mat.T, grad), ca.mtimes(a_in, s_mat), b_vec

    def full_step(self, step: np.ndarray) -> np.ndarray:
        """The step in z of a QP solution: itself, or for a condensed QP (a step in the inputs) the inputs'
        step with zero states (the line search re-predicts the states from x_0 and the inputs)."""
        if not self.condensed:
            return step
        dz = np.zeros(self.layout.nz)
        dz[self.layout.n_states :] = step
        return dz

    @staticmethod
    def _dynamics_rows(lay: Layout, dt: float) -> tuple[sp.csc_matrix, np.ndarray]:
        """dx_0 = 0 and dx_{k+1} - A dx_k - B du_k = 0 (the iterate itself is dynamically feasible)."""
        a, b = discrete_dynamics(dt)
        n = lay.horizon
        rows = sp.lil_matrix((NX * (n + 1), lay.nz))
        rows[0:NX, 0:NX] = np.eye(NX)
        for k in range(n):
            r = slice(NX * (k + 1), NX * (k + 2))
            rows[r, NX * (k + 1) : NX * (k + 2)] = np.eye(NX)
            rows[r, NX * k : NX * (k + 1)] = -a
            rows[r, lay.u_index(k)] = -b
        mat = rows.tocsc()
        mat.eliminate_zeros()
        return mat, np.zeros(mat.shape[0])

    def _param_layout(self, dims: list[int], lex_sizes: list[int]) -> ParamLayout:
        n1 = self.layout.horizon + 1
        pos = NU
        refs, weights, lex = [], [], []
        for d in dims:
            refs.append(slice(pos, pos + d * n1))
            pos += d * n1
        for d in dims:
            weights.append(slice(pos, pos + d * n1))
            pos += d * n1
        for s in lex_sizes:
            lex.append(slice(pos, pos + s))
            pos += s
        constants = slice(pos, pos + N_CONSTANTS)
        return ParamLayout(slice(0, NU), tuple(refs), tuple(weights), tuple(lex), constants, constants.stop)


def input_map(lay: Layout, dt: float) -> sp.csc_matrix:
    """S with dz = S du for a step that keeps x_0 and the dynamics: [T; I], T the states' response to the
    inputs (x_k = sum_{j<k} A^(k-1-j) B u_j), built by rolling out each unit input; exact zeros are left out."""
    nu = NU * lay.horizon
    columns = np.empty((lay.n_states, nu))
    for c in range(nu):
        unit = np.zeros(nu)
        unit[c] = 1.0
        columns[:, c] = rollout(np.zeros(NX), unit.reshape(lay.horizon, NU), dt).ravel()
    return sp.csc_matrix(np.vstack([columns, np.eye(nu)]))


def horizon_sqrt_weights(stage: np.ndarray, terminal: np.ndarray, horizon: int) -> np.ndarray:
    """sqrt of Q for k < N and of P at k = N, stacked k-major, shape ((N+1) dim,)."""
    w = np.vstack([np.tile(stage, (horizon, 1)), terminal[None, :]])
    return np.sqrt(w).ravel()


__all__ = ["LevelProblem", "ParamLayout", "SymbolicModel", "constants_vector", "horizon_sqrt_weights", "input_map"]
