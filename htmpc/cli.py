"""Command line of the controller library: ``htmpc sim`` (closed-loop square-wave run) and ``htmpc bench``
(timing benchmark). The installed ``htmpc`` command also has ``htmpc experiments``, added by
:mod:`experiments.cli` (the experiments use the controller and the planner, so they live above both)."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from htmpc.config import HTMPCConfig
from htmpc.errors import ConfigError, StackError
from htmpc.lexform import LEX_FORMS, lex_form_named
from htmpc.paramsets import DEFAULT_PARAMS, available_params, load_params
from stackbase.argtypes import number  # the argparse number type of every command line (htmpc, experiments)


def progress_bar(label: str):
    """A one-line progress bar on stderr (silent when stderr is not a terminal, except at the end)."""
    interactive = sys.stderr.isatty()

    def report(done: int, total: int) -> None:
        if interactive or done == total:
            bar = "#" * (30 * done // total)
            end = "\n" if done == total else "\r"
            sys.stderr.write(f"{label} [{bar:<30}] {done}/{total}{end}")
            sys.stderr.flush()

    return report


def _config(args: argparse.Namespace) -> HTMPCConfig:
    """The parameter set named by ``--params``, with the options given on the command line."""
    overrides: dict[str, Any] = {"weighted_sum": getattr(args, "weighted_sum", False)}
    for option, field in (("delta", "lex_tolerance"), ("max_iter", "max_iter")):
        if getattr(args, option) is not None:
            overrides[field] = getattr(args, option)
    if getattr(args, "lex_form", None) is not None:
        overrides["lex_form"] = lex_form_named(args.lex_form)
    return load_params(args.params).config(**overrides)


def _add_controller_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", default=DEFAULT_PARAMS, metavar="NAME|PATH",
                   help=f"parameter set: {', '.join(available_params())} or a TOML file ({DEFAULT_PARAMS})")
    p.add_argument("--lex-form", choices=list(LEX_FORMS), default=None,
                   help="lexicographic constraint: box |e| <= |e*| (proposed), cost_stage J_k <= J*_k per stage "
                        "(baseline, the authors' code) or cost_total J <= J* (the paper's equation); "
                        "default: the parameter set's (box)")
    p.add_argument("--delta", type=number(0.0), default=None,
                   help="lexicographic tolerance in the line search [m for box, cost units for the cost forms]; "
                        "default: the parameter set's (0.01)")
    p.add_argument("--max-iter", type=int, default=None,
                   help="SQP iterations per task per step (MAX_ITER); default: the parameter set's (1)")


def cmd_sim(args: argparse.Namespace) -> int:
    from htmpc.controller import HTMPC  # noqa: PLC0415  (keep --help fast)
    from htmpc.plotting import plot_run  # noqa: PLC0415
    from htmpc.sim import SimConfig, home_state, simulate, square_wave_tasks  # noqa: PLC0415

    config = _config(args)
    controller = HTMPC(config)
    tasks = square_wave_tasks(controller, peak=np.array(args.peak), preview=not args.waypoints)
    sim_cfg = SimConfig(duration=args.duration, noise_std=args.noise, delay_steps=args.delay, seed=args.seed)
    sys.stderr.write("preparing the controller (first run compiles and caches its C code)...\n")
    controller.prepare([t.kind for t in tasks])
    result = simulate(controller, tasks, home_state(controller), sim_cfg, progress=progress_bar("htmpc sim"))
    summary = {"scenario": {"peak": list(args.peak), "duration_s": args.duration, "params": config.params_name,
                            "lex_form": config.lex_form.name, "delta": config.lex_tolerance,
                            "max_iter": config.max_iter, "noise_std": args.noise,
                            "delay_steps": args.delay, "weighted_sum": args.weighted_sum,
                            "waypoints": args.waypoints},
               **result.summary()}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    series = {"t": result.t.tolist(), "q": result.x[:, :9].tolist(), "v": result.x[:, 9:].tolist(),
              **{f"{n}_error": result.errors[:, i].tolist() for i, n in enumerate(result.task_names)},
              "solve_time_s": result.solve_time.tolist(), "fallbacks": result.fallbacks}
    (out / "timeseries.json").write_text(json.dumps(series))
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    plot = plot_run(result, out / "square_wave.png", title=f"HTMPC square wave, peak {tuple(args.peak)}")
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        ee, base, st = summary["ee_error_mm"], summary["base_error_mm"], summary["solve_time_ms"]["total"]
        print(f"square wave {args.duration:.0f} s, {summary['steps']} control steps, {summary['fallbacks']} fallbacks")
        print(f"  EE error   mean {ee['mean']:.2f} mm, std {ee['std']:.2f} mm, max {ee['max']:.2f} mm")
        i8 = min(int(round(8.0 / 0.1)), len(result.t)) - 1
        print(f"  base error at 8 s {result.errors[i8, 1]:.3f} m, final {base['final'] / 1e3:.3f} m")
        print(f"  controller time per step: median {st['median']:.2f} ms, p99 {st['p99']:.2f} ms")
        print(f"  wrote {out / 'summary.json'}, {out / 'timeseries.json'}, {plot}")
    return 0


def _qp_settings(label: str):
    """``clarabel``, ``daqp``, optionally with ``+condensed``, as QP settings."""
    from htmpc.config import QPSettings  # noqa: PLC0415

    try:
        return QPSettings.from_label(label)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def format_bench(report: dict) -> str:
    """The benchmark's table for people: every backend side by side, ratios to the first one and to IPOPT."""
    targets, ipopt = report["targets_ms"], report["ipopt"]
    ref = report["reference_backend"]
    lines = [f"HTMPC per two-level step over {report['steps']} steps (target with the fastest backend: median <= "
             f"{targets['median']:g} ms, p99 <= {targets['p99']:g} ms); IPOPT to convergence on "
             f"{ipopt['compared_steps']} of the steps: median {ipopt['ipopt_step_ms']['median']:.1f} ms"]
    header = f"  {'backend':<20}" + "".join(f"{phase + ' med/p99':>22}" for phase in ("linearise", "qp", "line_search",
                                                                                   "other", "total"))
    lines += [header + f"{'cpu med/p99':>18}{'x ' + ref:>14}{'x IPOPT':>10}{'gap L1 %':>10}{'gap L2 %':>10}"
                       f"{'vs ' + ref:>22}"]
    for label, b in report["backends"].items():
        h = b["htmpc_step_ms"]
        cells = "".join(f"{h[phase]['median']:>12.3f} /{h[phase]['p99']:>7.3f}" for phase in
                        ("linearise", "qp", "line_search", "other", "total"))
        gaps = "".join(f"{100 * g['relative']['median']:>10.4f}" for g in b["cost_gap_per_level"])
        agree = b["agreement_with_reference"]
        cpu = b["step_cpu_ms"]
        lines.append(f"  {label:<20}{cells}{cpu['median']:>10.3f} /{cpu['p99']:>6.3f}"
                     f"{b['speedup_vs_reference_median']:>13.2f}x"
                     f"{b['ipopt_time_ratio_median']:>9.1f}x{gaps}"
                     f"   merit {agree['merit_relative_max']:.1e} z {agree['z_max_abs']:.1e}"
                     + (f"  ({b['fallbacks']} fallbacks)" if b["fallbacks"] else ""))
    fastest = report["backends"][report["fastest_backend"]]["htmpc_step_ms"]["total"]
    lines.append(f"fastest: {report['fastest_backend']}, median {fastest['median']:.3f} ms, p99 {fastest['p99']:.3f} ms"
                 f" (x {ref}: the first backend's median time over this one's; x IPOPT: IPOPT's over this one's on the"
                 " compared steps; gap: median of (SQP - IPOPT merit) / |IPOPT merit| per level; vs {ref}: largest"
                 " relative merit and absolute iterate differences; cpu: the step's CPU time, without waits for a core)"
                 .replace("{ref}", ref))
    return "\n".join(lines)


def cmd_bench(args: argparse.Namespace) -> int:
    from htmpc.bench import run_benchmark  # noqa: PLC0415

    report = run_benchmark(_config(args), ipopt_every=args.ipopt_every, progress=progress_bar("htmpc bench"),
                           backends=args.backends)
    print(json.dumps(report, indent=2) if args.json else format_bench(report))
    return 0


Command = Callable[[Any], None]
"""Adds one subcommand to the ``htmpc`` parser's subparsers (argparse's ``add_subparsers()`` object)."""


def build_parser(extra_commands: Sequence[Command] = ()) -> argparse.ArgumentParser:
    """The ``htmpc`` parser with ``sim`` and ``bench``, and any ``extra_commands`` (the installed command adds
    ``experiments``, which sits above the controller library: :mod:`experiments.cli`)."""
    parser = argparse.ArgumentParser(
        prog="htmpc",
        description="Hierarchical-Task MPC for a 9-DoF mobile manipulator (Ridgeback + UR10). "
                    "Runs the controller library without any middleware.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)

    sim = sub.add_parser("sim", help="closed-loop square-wave simulation (exact double integrator, 10 Hz control)",
                         description="EE holds its home position (level 1) while the base tracks a 16 s square "
                                     "wave (level 2): peak for 0-8 s, home for 8-16 s. Prints a summary and writes "
                                     "summary.json, timeseries.json and square_wave.png to --out.")
    _add_controller_options(sim)
    sim.add_argument("--peak", type=number(), nargs=2, default=(0.5278, -1.9324), metavar=("X", "Y"),
                     help="base peak target [m] (default: the paper's Table I case)")
    sim.add_argument("--duration", type=number(0.0, strict=True), default=16.0, help="simulated time [s] (16)")
    sim.add_argument("--noise", type=number(0.0), default=0.0, help="measurement noise std on q and v (0)")
    sim.add_argument("--delay", type=number(0, integer=True), default=0, help="actuation delay in control periods (0)")
    sim.add_argument("--seed", type=int, default=0, help="noise seed (0)")
    sim.add_argument("--weighted-sum", action="store_true", help="baseline: one MPC on the sum of both costs")
    sim.add_argument("--waypoints", action="store_true", help="baseline HTMPC_WPT: no preview of the base reference")
    sim.add_argument("--out", default="results/sim", help="output folder (results/sim)")
    sim.add_argument("--json", action="store_true", help="print the summary as JSON")
    sim.set_defaults(func=cmd_sim)

    bench = sub.add_parser("bench", help="per-step compute time in closed loop, beside IPOPT on the same problems",
                           description="Times every HTMPC step of the 16 s square-wave run (linearisation / QP / "
                                       "line search) and solves the same two-level lexicographic sequence to "
                                       "convergence with IPOPT every K-th step for the time ratio and cost gap.")
    _add_controller_options(bench)
    bench.add_argument("--ipopt-every", type=number(1, integer=True), default=4, metavar="K",
                       help="IPOPT comparison every K steps (4)")
    bench.add_argument("--backends", type=lambda text: [_qp_settings(b) for b in text.split(",")], default=None,
                       metavar="B,B,...", help="QP backends side by side, the first one the reference: clarabel, "
                       "daqp, each optionally +condensed (default: every available one, clarabel first)")
    bench.add_argument("--json", action="store_true", help="print the full report as JSON")
    bench.set_defaults(func=cmd_bench, weighted_sum=False)
    for add in extra_commands:
        add(sub)

    return parser


def main(argv: list[str] | None = None, extra_commands: Sequence[Command] = ()) -> int:
    args = build_parser(extra_commands).parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except StackError as exc:
        print(f"htmpc: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
