"""Run experiments by name, write each one's ``summary.json``, and for ``all`` the report."""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np

from experiments import arch_path, delivery, lexcst, squarewave, timing
from experiments.options import ExperimentOptions, Progress
from experiments.report import write_report
from htmpc.errors import ConfigError

log = logging.getLogger(__name__)

EXPERIMENTS: dict[str, ModuleType] = {
    "lexcst": lexcst, "squarewave": squarewave, "timing": timing, "delivery": delivery, "arch-path": arch_path,
}
"""Each module has ``NAME`` and ``run(options, progress) -> summary``."""
NAMES = (*EXPERIMENTS, "all")


def _json_default(value: object) -> object:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def run_experiment(name: str, options: ExperimentOptions, progress: Progress | None = None) -> dict:
    """Run one experiment, write ``options.out / name / summary.json`` and return the summary."""
    if name not in EXPERIMENTS:
        raise ConfigError(f"experiment {name!r} unknown; known: {list(NAMES)}")
    start = time.perf_counter()
    summary = EXPERIMENTS[name].run(options, progress)
    summary["wall_time_s"] = time.perf_counter() - start
    summary["options"] = {"seed": options.seed, "tests": options.tests, "plant": options.plant,
                          "duration_s": options.duration, "jobs": options.jobs, "params": options.param_set.name,
                          "solve_delay_s": options.solve_delay_s}
    summary["param_set"] = options.param_set.describe()
    path = options.folder(name) / "summary.json"
    path.write_text(json.dumps(summary, indent=2, default=_json_default))
    log.info("%s: wrote %s (%.1f s)", name, path, summary["wall_time_s"])
    return summary


def run_all(options: ExperimentOptions, progress_for: Callable[[str], Progress | None],
            report_copies: tuple[Path, ...] = ()) -> dict[str, dict]:
    """Every experiment, then ``options.out / REPORT.md`` (and the same text at each of ``report_copies``)."""
    summaries = {name: run_experiment(name, options, progress_for(name)) for name in EXPERIMENTS}
    write_reports(summaries, options, report_copies)
    return summaries


def load_summaries(out: Path) -> dict[str, dict]:
    """The summaries an earlier run wrote under ``out`` (every experiment that has one)."""
    found = {name: json.loads((Path(out) / name / "summary.json").read_text()) for name in EXPERIMENTS
             if (Path(out) / name / "summary.json").is_file()}
    if not found:
        raise ConfigError(f"no experiment summaries under {out}; run `htmpc experiments all` first")
    return found


def write_reports(summaries: dict[str, dict], options: ExperimentOptions, report_copies: tuple[Path, ...] = ()) -> None:
    """``options.out / REPORT.md`` from ``summaries``, and a copy with its figures at each of ``report_copies``."""
    out = Path(options.out)
    (out / "REPORT.md").write_text(write_report(summaries, options, ""))
    log.info("wrote %s", out / "REPORT.md")
    for path in report_copies:
        # A copy carries its own figures, so that it stays readable where the output folder is not kept.
        figures = path.parent / "report-figures"
        for png in out.glob("*/*.png"):
            target = figures / png.parent.name / png.name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(png, target)
        path.write_text(write_report(summaries, options, "report-figures/"))
        log.info("wrote %s with its figures in %s", path, figures)
