"""Controller benchmark: per-step compute time of HTMPC in closed loop, beside IPOPT on the same problems.

Every available QP backend runs side by side in the same closed loop, for the agreement of their steps and
the cost gap to IPOPT, and then alone in its own closed loop, for its time (see :func:`run_benchmark`).
The closed loop is the 16 s square-wave test (N 10, dt 0.1, EE hold above the base square wave, soft
bounds and self-collision on). At every ``ipopt_every``-th step the same two-level lexicographic
sequence is also solved to convergence by IPOPT through CasADi, warm-started like the SQP, with the
lexicographic constraint of level 2 imposed as the nonlinear box |e_1,kp| <= |e*_1,kp| + delta:
the time ratio and the cost gap of the one-iteration SQP against it are reported.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from htmpc.config import HTMPCConfig, QPSettings
from htmpc.controller import HTMPC, StepResult
from htmpc.lexform import LexBound
from htmpc.qp import daqp_available
from htmpc.sim import DoubleIntegratorPlant, SimConfig, home_state, square_wave_tasks
from htmpc.stmpc import LevelProblem
from htmpc.tasks import TrackingTask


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
        box = [np.abs(b.errors[1:]).ravel() + (self.config.tolerance(i) if b.tolerance is None else b.tolerance)
               for i, b in enumerate(bounds, start=1)]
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


def _timing_pass(controller: HTMPC, tasks: Sequence[TrackingTask], sim: SimConfig,
                 cfg: HTMPCConfig) -> tuple[np.ndarray, np.ndarray]:
    """``controller`` alone on the benchmark's closed loop from the home state: per step the phases of
    :data:`PHASES` and the thread's CPU time [ms]."""
    controller.reset()
    plant = DoubleIntegratorPlant(home_state(controller))
    n_steps = int(round(sim.duration / sim.control_period))
    n_sub = int(round(sim.control_period / sim.command_period))
    phases, cpu = [], []
    for step in range(n_steps):
        t = step * sim.control_period
        c0 = time.thread_time()
        result = controller.step(t, plant.x.copy(), tasks)
        cpu.append(time.thread_time() - c0)
        tm = result.status.timings
        phases.append([tm.linearise, tm.qp, tm.line_search, tm.other, tm.total])
        for j in range(n_sub):
            plant.apply(result.plan.velocity_command(t + (j + 1) * sim.command_period, cfg.limits),
                        sim.command_period)
    return np.array(phases) * 1e3, np.array(cpu) * 1e3


def _stats(values: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(values)), "p99": float(np.percentile(values, 99)),
            "mean": float(np.mean(values))}


def available_backends() -> list[QPSettings]:
    """The QP backends of the benchmark: Clarabel (the reference) and, when ``daqp`` is installed, DAQP,
    each on the full QP and on the condensed one."""
    variants = [QPSettings(), QPSettings(condense=True)]
    if daqp_available():
        variants += [QPSettings(backend="daqp", condense=True), QPSettings(backend="daqp")]
    return variants


PHASES = ("linearise", "qp", "line_search", "other", "total")


@dataclass
class _SideBySide:
    """What the side-by-side pass records per backend: phases per step [s], fallbacks, the steps' agreement with
    the reference backend, the cost gaps to IPOPT per level, and IPOPT's own times."""

    labels: list[str]
    n_levels: int
    phases: dict[str, list[list[float]]] = field(default_factory=dict)
    fallbacks: dict[str, int] = field(default_factory=dict)
    merit_diff: dict[str, list[float]] = field(default_factory=dict)
    z_diff: dict[str, list[float]] = field(default_factory=dict)
    gaps: dict[str, list[list[tuple[float, float]]]] = field(default_factory=dict)
    ipopt_times: list[float] = field(default_factory=list)
    compared: list[int] = field(default_factory=list)
    ipopt_fail: int = 0

    def __post_init__(self) -> None:
        for label in self.labels:
            self.phases[label], self.merit_diff[label], self.z_diff[label] = [], [], []
            self.fallbacks[label] = 0
            self.gaps[label] = [[] for _ in range(self.n_levels)]

    def record(self, results: dict[str, StepResult], controllers: dict[str, HTMPC]) -> None:
        """One control step of every backend: its phases, whether it fell back, its agreement."""
        ref_levels = controllers[self.labels[0]].last_levels
        for label in self.labels:
            status = results[label].status
            tm = status.timings
            self.phases[label].append([tm.linearise, tm.qp, tm.line_search, tm.other, tm.total])
            self.fallbacks[label] += status.fallback is not None
            levels = controllers[label].last_levels
            if status.fallback is None and results[self.labels[0]].status.fallback is None:
                pairs = list(zip(levels, ref_levels, strict=True))
                self.merit_diff[label].append(max(abs(a.merit - b.merit) / max(abs(b.merit), 1e-9) for a, b in pairs))
                self.z_diff[label].append(max(float(np.max(np.abs(a.z - b.z))) for a, b in pairs))

    def compare_ipopt(self, step: int, t: float, x: np.ndarray, warm: tuple[np.ndarray, np.ndarray],
                      ipopt: list[IpoptLevel], tasks: Sequence[TrackingTask], results: dict[str, StepResult],
                      controllers: dict[str, HTMPC]) -> None:
        """IPOPT on this step's level sequence from the warm start ``warm`` (z, u_prev) of the reference."""
        reference = controllers[self.labels[0]]
        refs, weights = reference.task_parameters(t, tasks)
        bounds: list[LexBound] = []
        (z, u_prev), elapsed = warm, 0.0
        saved_u_prev = reference.u_prev
        reference._u_prev = u_prev  # the parameters of this step, not the next one
        for level, level_ipopt in enumerate(ipopt, start=1):
            p = reference.level_parameters(level_ipopt.problem, refs[:level], weights[:level], bounds)
            z, merit, errors, dt_ipopt, ok = level_ipopt.solve(z, p, x, bounds)
            elapsed += dt_ipopt
            self.ipopt_fail += not ok
            for label in self.labels:
                if results[label].status.fallback is None:
                    sqp_merit = controllers[label].last_levels[level - 1].merit
                    self.gaps[label][level - 1].append((sqp_merit - merit, (sqp_merit - merit) / max(abs(merit), 1e-9)))
            e_star = errors[level - 1]
            w = weights[level - 1]
            bounds.append(LexBound(e_star, 0.5 * float(np.sum((w * e_star.ravel()) ** 2)), w))
        reference._u_prev = saved_u_prev
        self.ipopt_times.append(elapsed)
        self.compared.append(step)

    def backend_summary(self, label: str, alone: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict:
        """JSON-ready figures of backend ``label``: its times alone and side by side, agreement, cost gaps."""
        ms, step_cpu = alone[label]
        side = np.array(self.phases[label]) * 1e3
        same = ms[self.compared, 4]
        ipopt_ms = np.array(self.ipopt_times) * 1e3
        merit_diff, z_diff = self.merit_diff[label], self.z_diff[label]
        return {
            "htmpc_step_ms": {phase: _stats(ms[:, i]) for i, phase in enumerate(PHASES)},
            "htmpc_step_ms_side_by_side": {phase: _stats(side[:, i]) for i, phase in enumerate(PHASES)},
            "step_cpu_ms": _stats(step_cpu),
            "fallbacks": self.fallbacks[label],
            "speedup_vs_reference_median": float(np.median(alone[self.labels[0]][0][:, 4]) / np.median(ms[:, 4])),
            "ipopt_time_ratio_median": float(np.median(ipopt_ms / same)) if self.compared else float("nan"),
            "cost_gap_per_level": [
                {"level": i + 1, "absolute": _stats(np.array(g)[:, 0]), "relative": _stats(np.array(g)[:, 1])}
                for i, g in enumerate(self.gaps[label]) if g
            ],
            "agreement_with_reference": {
                "merit_relative_max": float(np.max(merit_diff)) if merit_diff else float("nan"),
                "merit_relative_median": float(np.median(merit_diff)) if merit_diff else float("nan"),
                "z_max_abs": float(np.max(z_diff)) if z_diff else float("nan"),
            },
        }


def run_benchmark(config: HTMPCConfig | None = None, ipopt_every: int = 4,
                  progress: Callable[[int, int], None] | None = None,
                  backends: Sequence[QPSettings] | None = None) -> dict:
    """Closed-loop timing of HTMPC with every QP backend, their agreement, and the IPOPT comparison.

    Side by side: one controller per backend steps from the same measured state at every control step (in
    an order that rotates); the first backend's plan drives the plant; the steps' agreement and the cost
    gaps to IPOPT come from this pass (its times too, as ``htmpc_step_ms_side_by_side``). Then each backend
    runs alone in its own closed loop, as in a controller process: ``htmpc_step_ms`` and the ratios are
    from that pass. Returns a JSON-ready dict; the top-level ``htmpc_step_ms`` and ``ipopt`` are the first
    backend's.
    """
    cfg = config or HTMPCConfig()
    variants = list(backends) if backends else available_backends()
    labels = [v.label for v in variants]
    if len(set(labels)) != len(labels):
        raise ValueError(f"backends listed twice: {labels}")
    controllers = {v.label: HTMPC(replace(cfg, qp=v)) for v in variants}
    reference = controllers[labels[0]]
    tasks = square_wave_tasks(reference)
    kinds = tuple(t.kind for t in tasks)
    t0 = time.perf_counter()
    reference.prepare(kinds)
    prepare_s = time.perf_counter() - t0
    for controller in controllers.values():
        controller.prepare(kinds)
    ipopt = [IpoptLevel(reference.symbolic_problem(kinds[: l + 1]), cfg) for l in range(len(kinds))]

    sim = SimConfig()
    plant = DoubleIntegratorPlant(home_state(reference))
    n_steps = int(round(sim.duration / sim.control_period))
    n_sub = int(round(sim.control_period / sim.command_period))
    record = _SideBySide(labels, len(kinds))
    for step in range(n_steps):
        t = step * sim.control_period
        x = plant.x.copy()
        warm = reference.warm_start(x, t), reference.u_prev
        results = {}
        for k in range(len(labels)):
            label = labels[(step + k) % len(labels)]
            results[label] = controllers[label].step(t, x, tasks)
        record.record(results, controllers)
        if ipopt_every and step % ipopt_every == 0 and results[labels[0]].status.fallback is None:
            record.compare_ipopt(step, t, x, warm, ipopt, tasks, results, controllers)
        for j in range(n_sub):
            plant.apply(results[labels[0]].plan.velocity_command(t + (j + 1) * sim.command_period, cfg.limits),
                        sim.command_period)
        if progress is not None:
            progress(step + 1, n_steps)

    # The timing: each backend alone in its own closed loop, as in a controller process (side by side, each
    # controller's code and data are evicted by the others' between its steps, which costs it ~30 %).
    alone = {label: _timing_pass(controllers[label], tasks, sim, cfg) for label in labels}
    per_backend = {label: record.backend_summary(label, alone) for label in labels}
    return _report(cfg, record, per_backend, alone, n_steps, prepare_s)


def _report(cfg: HTMPCConfig, record: _SideBySide, per_backend: dict[str, dict],
            alone: dict[str, tuple[np.ndarray, np.ndarray]], n_steps: int, prepare_s: float) -> dict:
    labels, compared = record.labels, record.compared
    nan_stats = {"median": float("nan"), "p99": float("nan"), "mean": float("nan")}
    first = per_backend[labels[0]]
    fastest = min(labels, key=lambda label: per_backend[label]["htmpc_step_ms"]["total"]["median"])
    return {
        "scenario": "square wave 16 s, peak (0.5278, -1.9324), N 10, dt 0.1, tasks [ee, base], "
                    "soft bounds + jerk + self-collision, MAX_ITER 1",
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine()},
        "params": cfg.params_name, "lex_form": cfg.lex_form.name, "lex_tolerance": cfg.lex_tolerance,
        "steps": n_steps, "prepare_s": prepare_s,
        "reference_backend": labels[0], "fastest_backend": fastest,
        "htmpc_step_ms": first["htmpc_step_ms"],
        "targets_ms": {"median": 1.0, "p99": 2.0},
        "cpu_note": "step_cpu_ms: the thread's CPU time per step (whole controller step), which leaves out the time "
                    "the process waited for a core; on a loaded machine the wall-clock figures are above it",
        "backends": per_backend,
        "ipopt": {
            "compared_steps": len(record.ipopt_times),
            "failures": record.ipopt_fail,
            "ipopt_step_ms": _stats(np.array(record.ipopt_times) * 1e3) if compared else nan_stats,
            "htmpc_step_ms_same_steps": _stats(alone[labels[0]][0][compared, 4]) if compared else nan_stats,
            "time_ratio_median": first["ipopt_time_ratio_median"],
            "cost_gap_per_level": first["cost_gap_per_level"],
            "cost_gap_note": "merit of the one-iteration SQP minus IPOPT's converged merit at the same step "
                             "(tracking + effort + barriers of that level); relative to |IPOPT merit|. IPOPT solves "
                             "the reference backend's problems; the other backends' differ from them by their "
                             "warm starts only (QP-tolerance level).",
        },
    }
