"""``htmpc experiments``: the paper's experiments and their report, added to the controller's command line.

The installed ``htmpc`` command is :func:`main` here: the controller library's ``sim`` and ``bench``
(:mod:`htmpc.cli`) plus ``experiments``, which use the controller and the planner and so sit above both.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from experiments.plant import PLANT_CHOICES
from htmpc import cli as htmpc_cli
from htmpc.paramsets import DEFAULT_PARAMS, available_params

EXPERIMENT_NAMES = ("lexcst", "squarewave", "arch-path", "delivery", "timing", "all", "report")
DEFAULT_EXPERIMENTS_OUT = "results"
COMMITTED_REPORT = Path("docs/REPORT.md")
"""With the default --out, ``experiments all`` also writes the report here (to be committed)."""


def _print_experiment(name: str, summary: dict) -> None:
    """A few headline lines per experiment for people; the full numbers are in summary.json."""
    if name == "squarewave":
        for plant, p in summary["plants"].items():
            m = p["methods"]
            print(f"squarewave ({plant}, {summary['tests']} tests): Part 2 HTMPC {m['HTMPC']['part2']['mean']:.3f}, "
                  f"HTIDKC {m['HTIDKC']['part2']['mean']:.3f}, HTMPC_WPT {m['HTMPC_WPT']['part2']['mean']:.3f}; "
                  f"improvement over HTIDKC {100 * p['part2_improvement_over_htidkc']:.1f} % (paper 42 %)")
    elif name == "lexcst":
        for plant, p in summary["plants"].items():
            cells = ", ".join(f"{k} {v['ee_error_mm']['mean']:.2f}/{v['ee_error_mm']['std']:.2f} mm Part 2 "
                              f"{v['part2']:.3f}" for k, v in p["table_i"].items())
            print(f"lexcst ({plant}): {cells}")
    elif name == "timing":
        for ctrl, v in summary["controllers"].items():
            print(f"timing {ctrl} ({v['rate_hz']} Hz): median {v['total']['median']:.2f} ms, "
                  f"p99 {v['total']['p99']:.2f} ms")
    elif name == "delivery":
        times = ", ".join(f"{a} {v['time_s'] if v['time_s'] is None else round(v['time_s'], 1)} s"
                          for a, v in summary["architectures"].items())
        speedup = summary["speedup"]
        print(f"delivery: {times}; speed-up {'-' if speedup is None else f'{speedup:.2f}x'} (paper 2.3x)")
    elif name == "arch-path":
        for row in summary["runs"]:
            time = "-" if row["time_s"] is None else f"{row['time_s']:.1f} s"
            print(f"arch-path h={row['height_m']} {row['architecture']}: finished {row['finished']}, "
                  f"time {time}, closest to EE1 {row['closest_to_ee1_m']:.2f} m")
    print(f"  {name}: {summary['wall_time_s']:.1f} s wall")


def cmd_experiments(args: argparse.Namespace) -> int:
    from experiments.options import ExperimentOptions  # noqa: PLC0415  (keep --help fast)
    from experiments.runner import load_summaries, run_all, run_experiment, write_reports  # noqa: PLC0415

    options = ExperimentOptions(seed=args.seed, tests=args.tests, out=Path(args.out), plant=args.plant,
                                duration=args.duration, jobs=args.jobs, params=args.params,
                                solve_delay_s=args.solve_delay,
                                second_seed=None if args.second_seed < 0 else args.second_seed)
    if args.name == "report":  # re-render REPORT.md from the summaries of an earlier run (same options)
        copies = (COMMITTED_REPORT,) if args.out == DEFAULT_EXPERIMENTS_OUT else ()
        write_reports(load_summaries(Path(args.out)), options, copies)
        print(f"wrote {Path(args.out) / 'REPORT.md'}" + (f" and {COMMITTED_REPORT}" if copies else ""))
        return 0
    if args.name == "all":
        copies = (COMMITTED_REPORT,) if args.out == DEFAULT_EXPERIMENTS_OUT else ()
        summaries = run_all(options, lambda n: htmpc_cli.progress_bar(f"experiments {n}"), copies)
    else:
        progress = htmpc_cli.progress_bar(f"experiments {args.name}")
        summaries = {args.name: run_experiment(args.name, options, progress)}
    if args.json:
        print(json.dumps(summaries if args.name == "all" else summaries[args.name], indent=2, default=str))
    else:
        for name, summary in summaries.items():
            _print_experiment(name, summary)
        where = Path(args.out)
        print(f"wrote {where}/<experiment>/summary.json and figures"
              + (f", {where / 'REPORT.md'}" if args.name == "all" else "")
              + (f" and {COMMITTED_REPORT}" if args.name == "all" and args.out == DEFAULT_EXPERIMENTS_OUT else ""))
    return 0


def add_experiments_command(subparsers: Any) -> None:
    """Add ``experiments`` to the ``htmpc`` parser's subparsers."""
    exp = subparsers.add_parser(
        "experiments", help="the paper's experiments (Sec. VI): summary.json, figures, a report",
        description="lexcst: Table I lexicographic constraints; squarewave: the random square-wave "
                    "tests, HTMPC vs HTIDKC vs HTMPC_WPT; arch-path: HT-Arch vs ST-Arch base paths; "
                    "delivery: three people, four rounds, execution time; timing: compute time per "
                    "step; all: every one and REPORT.md (also docs/REPORT.md with the default --out); report: "
                    "REPORT.md again from the summaries under --out (give the options of that run).")
    exp.add_argument("name", choices=EXPERIMENT_NAMES, help="experiment to run")
    exp.add_argument("--seed", type=int, default=0, help="seed of the random tests and of the noise (0)")
    exp.add_argument("--tests", type=int, default=25, metavar="K", help="random square-wave tests (25)")
    exp.add_argument("--plant", choices=PLANT_CHOICES, default="both",
                     help="plant: exact model (ideal), 1 mm noise + one-period actuation delay (realistic), the "
                          "authors' loop (authors: plan applied after its solve time, accelerations integrated "
                          "at 100 Hz, velocity plant), both = ideal + realistic, all = the three (both)")
    exp.add_argument("--solve-delay", type=htmpc_cli.number(0.0), default=None, metavar="S",
                     help="authors plant: apply each plan S seconds after its measurement (default: its measured "
                          "solve time; the paper's average is 0.063)")
    exp.add_argument("--second-seed", type=int, default=-1, metavar="S",
                     help="squarewave: also run the tests of seed S (HTMPC, HTIDKC, HTMPC_EEW10) for the fairness "
                          "check (a negative S: not run; default -1)")
    exp.add_argument("--params", default=DEFAULT_PARAMS, metavar="NAME|PATH",
                     help=f"controller parameter set: {', '.join(available_params())} or a TOML file "
                          f"({DEFAULT_PARAMS})")
    exp.add_argument("--duration", type=float, default=16.0,
                     help="square-wave test length [s], the step at half of it (16; shorter for smoke tests)")
    exp.add_argument("--jobs", type=htmpc_cli.number(1, integer=True), default=2, metavar="N",
                     help="worker processes for the square-wave tests (2; 1 runs them in this process)")
    exp.add_argument("--out", default=DEFAULT_EXPERIMENTS_OUT, help="output folder (results)")
    exp.add_argument("--json", action="store_true", help="print the summary as JSON")
    exp.set_defaults(func=cmd_experiments)


def main(argv: list[str] | None = None) -> int:
    """The ``htmpc`` command: ``sim``, ``bench`` and ``experiments``."""
    return htmpc_cli.main(argv, extra_commands=(add_experiments_command,))


if __name__ == "__main__":
    sys.exit(main())
