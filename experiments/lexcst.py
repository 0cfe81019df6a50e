"""Lexicographic constraint formulations (paper Table I, Fig. 6) on the Table I square-wave case.

Variants (REFERENCE.md): the cost-value baseline J_i <= J_i* + δ with δ 0.00018 (low) and 0.018 (high),
and the proposed box |e_k,p| <= |e*_k,p| + δ with δ 0.001 (low), 0.01 (high) and 0. Reported: EE error
[mm] avg/std over the run, the normalised base error (Part 1 / Part 2) and when Part 2 settles inside
5 %. A sensitivity table (box form) varies δ and the EE weights, the library defaults untouched.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from experiments import figures
from experiments.options import ExperimentOptions, Progress
from experiments.square_wave_run import SquareWaveCase, SquareWaveRun, run_htmpc
from htmpc.controller import HTMPC
from htmpc.lexform import BOX, COST_STAGE, LexForm
from htmpc.lexform import COST_TOTAL as TOTAL
from htmpc.paramsets import available_params, load_params
from htmpc.sim import TABLE_I_PEAK

log = logging.getLogger(__name__)

NAME = "lexcst"
SETTLING_BAND = 0.05
"""Part 2 has settled once its normalised base error stays below this [-] (the paper's 5 % band)."""


@dataclass(frozen=True)
class Variant:
    """One lexicographic-constraint setting.

    Attributes:
        key: identifier in the summary.
        form: the lexicographic form (:mod:`htmpc.lexform`).
        delta: δ [m for box, cost units for cost].
        level: "low", "high" or "zero" (Table I's columns).
        ee_weights: (Q, P) of the EE task [1/m²].
    """

    key: str
    form: LexForm
    delta: float
    level: str
    ee_weights: tuple[float, float] = (1.0, 10.0)


TABLE_I = (
    Variant("cost_low", COST_STAGE, 0.00018, "low"),
    Variant("cost_high", COST_STAGE, 0.018, "high"),
    Variant("box_low", BOX, 0.001, "low"),
    Variant("box_high", BOX, 0.01, "high"),
    Variant("box_zero", BOX, 0.0, "zero"),
)
SENSITIVITY = (
    Variant("box_high_eew10", BOX, 0.01, "high", (10.0, 100.0)),
    Variant("box_low_eew10", BOX, 0.001, "low", (10.0, 100.0)),
    Variant("box_3mm", BOX, 0.003, "mid"),
    Variant("cost_high_eew10", COST_STAGE, 0.18, "high", (10.0, 100.0)),
)
"""Beyond Table I: EE weights x10 (a cost-form δ scaled x10 with them), and an intermediate box δ."""
COST_TOTAL = (
    Variant("cost_total_low", TOTAL, 0.00018, "low"),
    Variant("cost_total_high", TOTAL, 0.018, "high"),
)
"""The cost-value form on the total J (the paper's equation) at Table I's tolerances, beside the authors'
per-stage form (``cost_low``, ``cost_high``)."""
PAPER_TABLE_I_MM = {"cost_low": (3.24, 0.56), "cost_high": (6.25, 2.73), "box_low": (3.07, 0.73),
                    "box_high": (3.42, 1.55)}
"""EE tracking error (avg, std) [mm] of the paper's Table I."""


def settling_time(run: SquareWaveRun, band: float = SETTLING_BAND) -> float | None:
    """Time after the switch [s] from which Part 2's normalised error stays below ``band``; None if never."""
    part2 = run.metric.normalised2
    outside = np.flatnonzero(part2 >= band)
    if len(outside) == len(part2):
        return None
    first_inside = 0 if len(outside) == 0 else int(outside[-1]) + 1
    if first_inside >= len(part2):
        return None
    t2 = run.t[run.metric.split:]
    return float(t2[first_inside] - t2[0])


def _variant_summary(variant: Variant, run: SquareWaveRun) -> dict:
    return {
        "form": variant.form.name, "delta": variant.delta, "level": variant.level,
        "ee_weights": list(variant.ee_weights),
        "ee_error_mm": {"mean": 1e3 * float(np.mean(run.ee_error)), "std": 1e3 * float(np.std(run.ee_error)),
                        "max": 1e3 * float(np.max(run.ee_error))},
        "part1": run.metric.part1, "part2": run.metric.part2,
        "base_error_at_switch_m": float(run.base_error[run.metric.split]),
        "part2_settling_s": settling_time(run), "fallbacks": run.fallbacks,
    }


def table_i_fit(table_i: dict) -> dict:
    """How close Table I is to the paper: the mean relative error over its eight numbers (EE avg and std of
    the four rows), each row's relative EE-mean error, whether every EE mean is within 30 %, and whether
    the cost form's Part 2 orders as Fig. 6 (higher δ, lower Part 2) and the box form's too."""
    errors, mean_errors = [], {}
    for key, (avg, std) in PAPER_TABLE_I_MM.items():
        ours = table_i[key]["ee_error_mm"]
        mean_errors[key] = abs(ours["mean"] - avg) / avg
        errors += [mean_errors[key], abs(ours["std"] - std) / std]
    return {
        "mean_relative_error": float(np.mean(errors)), "ee_mean_relative_error": mean_errors,
        "ee_means_within_30pct": bool(all(e <= 0.3 for e in mean_errors.values())),
        "part2_order_cost": bool(table_i["cost_high"]["part2"] < table_i["cost_low"]["part2"]),
        "part2_order_box": bool(table_i["box_high"]["part2"] < table_i["box_low"]["part2"]),
    }


def _run_set(options: ExperimentOptions, params: str, out, progress: Progress | None, done: list[int],
             total: int, figures_too: bool) -> tuple[dict, list[str]]:
    """Every variant on the Table I case, on each plant option, with the parameter set ``params``."""
    param_set = load_params(params)
    case = SquareWaveCase(tuple(TABLE_I_PEAK), options.duration)
    variants = TABLE_I + COST_TOTAL + SENSITIVITY
    controllers: dict[tuple[LexForm, float], HTMPC] = {}
    plants: dict = {}
    written: list[str] = []
    for plant in options.plants:
        runs: dict[str, SquareWaveRun] = {}
        for variant in variants:
            key = (variant.form, variant.delta)
            if key not in controllers:
                controllers[key] = HTMPC(param_set.config(lex_form=variant.form, lex_tolerance=variant.delta))
                controllers[key].prepare(("ee", "base"))
            runs[variant.key] = run_htmpc(controllers[key], case, plant, options.noise_seed(0),
                                          ee_weights=variant.ee_weights, label=variant.key)
            done[0] += 1
            if progress is not None:
                progress(done[0], total)
        table = {v.key: _variant_summary(v, runs[v.key]) for v in TABLE_I}
        plants[plant.name] = {
            "description": plant.describe(),
            "table_i": table,
            "cost_total": {v.key: _variant_summary(v, runs[v.key]) for v in COST_TOTAL},
            "sensitivity": {v.key: _variant_summary(v, runs[v.key]) for v in SENSITIVITY},
            "fit": table_i_fit(table),
        }
        if figures_too:
            written.append(_convergence(runs, out / f"base_error_convergence_{plant.name}.png", plant.name))
    return plants, written


def run(options: ExperimentOptions, progress: Progress | None = None) -> dict:
    """Table I (and the extra variants) on each plant option with the experiment's parameter set, and again
    with every other shipped set (``by_params``) for the comparison of the sets."""
    out = options.folder(NAME)
    others = [name for name in available_params() if name != options.param_set.name]
    n_variants = len(TABLE_I + COST_TOTAL + SENSITIVITY)
    total, done = (1 + len(others)) * len(options.plants) * n_variants, [0]
    summary: dict = {"case": {"peak": list(TABLE_I_PEAK), "duration_s": options.duration},
                     "paper_table_i_mm": {k: list(v) for k, v in PAPER_TABLE_I_MM.items()},
                     "settling_band": SETTLING_BAND, "params": options.param_set.name, "plants": {},
                     "figures": [], "by_params": {}}
    summary["plants"], summary["figures"] = _run_set(options, options.params, out, progress, done, total, True)
    for name in others:
        summary["by_params"][name] = {"plants": _run_set(options, name, out, progress, done, total, False)[0]}
    return summary


def _convergence(runs: dict[str, SquareWaveRun], path, plant: str) -> str:
    fig, (ax1, ax2, ax_ee) = figures.new(3, 1, size=(8, 9))
    styles = {"cost_low": ("tab:orange", "--"), "cost_high": ("tab:orange", "-"), "box_low": ("tab:blue", "--"),
              "box_high": ("tab:blue", "-"), "box_zero": ("tab:gray", ":")}
    for key, (colour, style) in styles.items():
        r = runs[key]
        n = r.metric.split
        ax1.plot(r.t[:n], r.metric.normalised1, color=colour, ls=style, label=key)
        ax2.plot(r.t[n:] - r.t[n], r.metric.normalised2, color=colour, ls=style, label=key)
        ax_ee.plot(r.t, 1e3 * r.ee_error, color=colour, ls=style, label=key)
    for ax, title in ((ax1, "Part 1 (peak): err / err(0)"), (ax2, "Part 2 (home): err / err(switch)")):
        ax.axhspan(0.0, SETTLING_BAND, color="red", alpha=0.15)
        ax.set_ylabel("normalised base error [-]")
        ax.set_title(title)
    ax2.set_xlabel("time since the switch [s]")
    ax_ee.set_ylabel("EE error [mm]")
    ax_ee.set_xlabel("time [s]")
    for ax in (ax1, ax2, ax_ee):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(f"Lexicographic constraints on the Table I case ({plant} plant)")
    return figures.save(fig, path)
