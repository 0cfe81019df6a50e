"""Controller benchmark: per-step compute time of HTMPC in closed loop, beside IPOPT on the same problems.

The closed loop is the 16 s square-wave test (N 10, dt 0.1, EE hold above the base square wave, soft
bounds and self-collision on). At every ``ipopt_every``-th step the same two-level lexicographic
sequence is also solved to convergence by IPOPT through CasADi, warm-started like the SQP, with the
lexicographic constraint of level 2 imposed as the nonlinear box |e_1,kp| <= |e*_1,kp| + delta:
the time ratio and the cost gap of the one-iteration SQP against it are reported.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from htmpc.config import HTMPCConfig
from htmpc.controller import HTMPC
from htmpc.sim import DoubleIntegratorPlant, SimConfig, home_state, square_wave_tasks
from htmpc.sqp import LexBound
from htmpc.stmpc import LevelProblem


class IpoptLevel:
    """IPOPT on one level's NLP: the level's merit, exact dynamics, nonlinear lexicographic boxes."""

    def __init__(self, problem: LevelProblem, config: HTMPCConfig) -> None:
        self.problem = problem
        self.config = config
        n_dims = [e.numel() // (problem.layout.horizon + 1) for e in problem.errors]
        lex = [e[d:] for e, d in zip(problem.errors[:-1], n_dims[:-1], strict=True)]
        g = ca.vertcat(ca.mtimes(ca.DM(problem.a_eq), problem.z), *lex)
        self.n_eq = problem.a_eq.shape[0]
        opts: dict[str, Any] = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-8,
                "ipopt.warm_start_init_point": "yes"}
        self.solver = ca.nlpsol(f"ipopt_{problem.qp.name()}", "ipopt", {"x": problem.z, "p": problem.p,
                                "f": problem.merit_expr, "g": g}, opts)
        self.merit = ca.Function("merit", [problem.z, problem.p], [problem.merit_expr, *problem.errors])

    def solve(self, z0: np.ndarray, p: np.ndarray, x0: np.ndarray, bounds: list[LexBound]):
        rhs = np.concatenate([x0, np.zeros(self.n_eq - x0.size)])
        box = [np.abs(b.errors[1:]).ravel() + self.config.tolerance(i) for i, b in enumerate(bounds, start=1)]
        lbg = np.concatenate([rhs, *[-b for b in box]])
        ubg = np.concatenate([rhs, *box])
        t0 = time.perf_counter()
        sol = self.solver(x0=z0, p=p, lbg=lbg, ubg=ubg)
        elapsed = time.perf_counter() - t0
        z = np.array(sol["x"]).ravel()
        out = self.merit(z, p)
        n1 = self.problem.layout.horizon + 1
        errors = [np.array(e).reshape(n1, -1) for e in out[1:]]
        return z, float(out[0]), errors, elapsed, self.solver.stats()["success"]


def _stats(values: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(values)), "p99": float(np.percentile(values, 99)),
            "mean": float(np.mean(values))}


def run_benchmark(config: HTMPCConfig | None = None, ipopt_every: int = 4,
                  progress: Callable[[int, int], None] | None = None) -> dict:
    """Closed-loop timing of HTMPC and the IPOPT comparison; returns a JSON-ready dict."""
    cfg = config or HTMPCConfig()
    controller = HTMPC(cfg)
    tasks = square_wave_tasks(controller)
    kinds = tuple(t.kind for t in tasks)
    t0 = time.perf_counter()
    controller.prepare(kinds)
    prepare_s = time.perf_counter() - t0
    ipopt = [IpoptLevel(controller.level_problem(kinds[: l + 1]), cfg) for l in range(len(kinds))]

    sim = SimConfig()
    plant = DoubleIntegratorPlant(home_state(controller))
    n_steps = int(round(sim.duration / sim.control_period))
    n_sub = int(round(sim.control_period / sim.command_period))
    phases: list[list[float]] = []
    ipopt_times: list[float] = []
    sqp_times: list[float] = []
    gaps: list[list[tuple[float, float]]] = [[] for _ in kinds]
    ipopt_fail = 0
    for step in range(n_steps):
        t = step * sim.control_period
        x = plant.x.copy()
        z_ws, u_prev = controller.warm_start(x, t), controller.u_prev
        result = controller.step(t, x, tasks)
        tm = result.status.timings
        phases.append([tm.linearise, tm.qp, tm.line_search, tm.total])
        if ipopt_every and step % ipopt_every == 0 and result.status.fallback is None:
            refs, weights = controller.task_parameters(t, tasks)
            bounds: list[LexBound] = []
            z, elapsed = z_ws, 0.0
            saved_u_prev = controller.u_prev
            controller._u_prev = u_prev  # the parameters of this step, not the next one
            for level, level_ipopt in enumerate(ipopt, start=1):
                p = controller.level_parameters(level_ipopt.problem, refs[:level], weights[:level], bounds)
                z, merit, errors, dt_ipopt, ok = level_ipopt.solve(z, p, x, bounds)
                elapsed += dt_ipopt
                ipopt_fail += not ok
                sqp_merit = controller.last_levels[level - 1].merit
                gaps[level - 1].append((sqp_merit - merit, (sqp_merit - merit) / max(abs(merit), 1e-9)))
                e_star = errors[level - 1]
                w = weights[level - 1]
                bounds.append(LexBound(e_star, 0.5 * float(np.sum((w * e_star.ravel()) ** 2)), w))
            controller._u_prev = saved_u_prev
            ipopt_times.append(elapsed)
            sqp_times.append(tm.total)
        for j in range(n_sub):
            plant.apply(result.plan.velocity_command(t + (j + 1) * sim.command_period, cfg.limits),
                        sim.command_period)
        if progress is not None:
            progress(step + 1, n_steps)

    ms = np.array(phases) * 1e3
    ipopt_ms, sqp_ms = np.array(ipopt_times) * 1e3, np.array(sqp_times) * 1e3
    return {
        "scenario": "square wave 16 s, peak (0.5278, -1.9324), N 10, dt 0.1, tasks [ee, base], "
                    "soft bounds + jerk + self-collision, MAX_ITER 1",
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine()},
        "params": cfg.params_name, "lex_form": cfg.lex_form, "lex_tolerance": cfg.lex_tolerance,
        "steps": n_steps, "prepare_s": prepare_s,
        "htmpc_step_ms": {phase: _stats(ms[:, i]) for i, phase in
                          enumerate(("linearise", "qp", "line_search", "total"))},
        "targets_ms": {"median": 3.0, "p99": 6.0},
        "ipopt": {
            "compared_steps": len(ipopt_times),
            "failures": ipopt_fail,
            "ipopt_step_ms": _stats(ipopt_ms),
            "htmpc_step_ms_same_steps": _stats(sqp_ms),
            "time_ratio_median": float(np.median(ipopt_ms / sqp_ms)),
            "cost_gap_per_level": [
                {"level": i + 1, "absolute": _stats(np.array(g)[:, 0]), "relative": _stats(np.array(g)[:, 1])}
                for i, g in enumerate(gaps)
            ],
            "cost_gap_note": "merit of the one-iteration SQP minus IPOPT's converged merit at the same step "
                             "(tracking + effort + barriers of that level); relative to |IPOPT merit|",
        },
    }
