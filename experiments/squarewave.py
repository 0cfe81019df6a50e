"""Random square-wave tests (paper Sec. VI-A, VI-C): HTMPC vs HTIDKC vs HTMPC_WPT.

``tests`` peaks from the seeded generator of REFERENCE.md; each method runs every test on each plant
option. Reported per method and part: the normalised base error's time average, mean and std over the
tests, and the Part 2 improvement of HTMPC over HTIDKC (paper: 42 %). Figures: a violin plot, a radial
heat map of Part 2 over the peak direction, and one error-vs-time example (the Table I peak).
"""

from __future__ import annotations

import logging
import multiprocessing
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from experiments import figures
from experiments.metrics import EE_HOME_XY, mean_std, peak_direction, random_peaks
from experiments.options import ExperimentOptions, Progress
from experiments.plant import PlantOptions
from experiments.square_wave_run import METHODS, Method, SquareWaveCase, SquareWaveRun, run_method
from htmpc.config import HTMPCConfig
from htmpc.controller import HTMPC
from htmpc.htidkc import HTIDKC
from htmpc.sim import TABLE_I_PEAK

log = logging.getLogger(__name__)

NAME = "squarewave"
PAPER = {"part2_improvement_over_htidkc": 0.42, "htmpc_beats_wpt": True}
"""The paper's claims (Fig. 7): HTMPC's Part 2 error is 42 % below HTIDKC's and below HTMPC_WPT's."""


def _method_stats(runs: list[SquareWaveRun]) -> dict:
    return {
        "part1": mean_std([r.metric.part1 for r in runs]),
        "part2": mean_std([r.metric.part2 for r in runs]),
        "ee_error_mm": mean_std([1e3 * float(np.mean(r.ee_error)) for r in runs]),
        "solve_time_ms_median": float(np.median(np.concatenate([r.solve_time_ms for r in runs]))),
        "fallbacks": int(sum(r.fallbacks for r in runs)),
    }


FAIRNESS = {"min_part2_lead": 0.42, "max_ee_ratio": 1.5}
"""The fairness check of Fig. 8: HTMPC's Part 2 lead over HTIDKC at least the paper's 42 % while its mean EE
error is at most 1.5x HTIDKC's (the paper's protocol tunes both to a similar top task)."""
SECOND_SEED_METHODS: tuple[Method, ...] = ("HTMPC", "HTIDKC", "HTMPC_EEW10")


def fairness(stats: dict) -> dict:
    """Per HTMPC variant: Part 2 lead over HTIDKC, EE error ratio to HTIDKC's, and whether both meet
    :data:`FAIRNESS`."""
    ref = stats["HTIDKC"]
    out = {}
    for method in ("HTMPC", "HTMPC_EEW10"):
        if method not in stats:
            continue
        lead = 1.0 - stats[method]["part2"]["mean"] / ref["part2"]["mean"]
        ratio = stats[method]["ee_error_mm"]["mean"] / ref["ee_error_mm"]["mean"]
        out[method] = {"part2_lead": lead, "ee_ratio": ratio, "ee_error_mm": stats[method]["ee_error_mm"]["mean"],
                       "htidkc_ee_error_mm": ref["ee_error_mm"]["mean"],
                       "meets": bool(lead >= FAIRNESS["min_part2_lead"] and ratio <= FAIRNESS["max_ee_ratio"])}
    return out


def _plant_summary(runs: dict[str, list[SquareWaveRun]]) -> dict:
    stats = {m: _method_stats(rs) for m, rs in runs.items()}
    p2 = {m: s["part2"]["mean"] for m, s in stats.items()}
    wins = sum(a.metric.part2 < b.metric.part2 for a, b in zip(runs["HTMPC"], runs["HTIDKC"], strict=True))
    out = {
        "methods": stats,
        "part2_improvement_over_htidkc": 1.0 - p2["HTMPC"] / p2["HTIDKC"],
        "tuned_part2_improvement_over_htidkc": 1.0 - p2["HTMPC_EEW10"] / p2["HTIDKC"],
        "part1_ratio_htidkc_to_htmpc": stats["HTIDKC"]["part1"]["mean"] / stats["HTMPC"]["part1"]["mean"],
        "tests_htmpc_beats_htidkc_part2": int(wins),
        "fairness": fairness(stats),
        "tests": [r.summary() for m in runs for r in runs[m]],
    }
    if "HTMPC_WPT" in p2:
        out["part2_improvement_over_wpt"] = 1.0 - p2["HTMPC"] / p2["HTMPC_WPT"]
    return out


Job = tuple[Method, SquareWaveCase, PlantOptions, int]
"""One closed-loop run: (method, test, plant, noise seed)."""

_controllers: tuple[HTMPC, HTIDKC] | None = None
"""The controllers of this process (a pool worker builds them once and reuses them for all its runs)."""


def _new_controllers(config: HTMPCConfig) -> tuple[HTMPC, HTIDKC]:
    htmpc, htidkc = HTMPC(config), HTIDKC()
    htmpc.prepare(("ee", "base"))
    return htmpc, htidkc


def _init_worker(config: HTMPCConfig) -> None:
    global _controllers
    _controllers = _new_controllers(config)


def _run_job(job: Job) -> SquareWaveRun:
    """A pool worker's run (each run resets the controller, so it depends on its job only)."""
    if _controllers is None:
        raise RuntimeError("a square-wave worker ran a job before its initializer built the controllers")
    method, case, plant, seed = job
    return run_method(method, *_controllers, case, plant, seed)


def run_jobs(jobs: list[Job], workers: int, config: HTMPCConfig,
             progress: Progress | None = None) -> list[SquareWaveRun]:
    """Every job's run with the controller ``config``, in the order of ``jobs``: in this process for ``workers``
    1, else in a pool of that many processes (each run resets its controller and seeds its noise, so the results
    are the same)."""
    results: list[SquareWaveRun | None] = [None] * len(jobs)
    if workers <= 1 or len(jobs) <= 1:
        htmpc, htidkc = _new_controllers(config)
        for i, (method, case, plant, seed) in enumerate(jobs):
            results[i] = run_method(method, htmpc, htidkc, case, plant, seed)
            if progress is not None:
                progress(i + 1, len(jobs))
    else:
        context = multiprocessing.get_context("spawn")  # no fork of a process with CasADi/BLAS state and threads
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=context,
                                 initializer=_init_worker, initargs=(config,)) as pool:
            futures = {pool.submit(_run_job, job): i for i, job in enumerate(jobs)}
            for done, future in enumerate(as_completed(futures), start=1):
                results[futures[future]] = future.result()
                if progress is not None:
                    progress(done, len(jobs))
    return [r for r in results if r is not None]


def _test_jobs(options: ExperimentOptions, seed: int, methods: tuple[Method, ...], plant: PlantOptions) -> list[Job]:
    """Every test of ``seed`` with ``methods`` on ``plant`` (tests outer, methods inner); noise seeds 1000 seed +
    test."""
    peaks = random_peaks(np.random.default_rng(seed), options.tests)
    return [(method, SquareWaveCase(tuple(peak), options.duration), plant, 1000 * seed + i)
            for i, peak in enumerate(peaks) for method in methods]


def _collect(results, tests: int, methods: tuple[Method, ...]) -> dict[str, list[SquareWaveRun]]:
    """The next ``tests`` x ``methods`` runs of ``results``, by method (the order of :func:`_test_jobs`)."""
    runs: dict[str, list[SquareWaveRun]] = {m: [] for m in methods}
    for _ in range(tests):
        for method in methods:
            runs[method].append(next(results))
    return runs


def run(options: ExperimentOptions, progress: Progress | None = None) -> dict:
    """Run every test with every method on every plant option (in ``options.jobs`` processes), and the second
    seed's tests on the first plant; write figures; return the summary."""
    out = options.folder(NAME)
    peaks = random_peaks(np.random.default_rng(options.seed), options.tests)
    plants = options.plants
    second = options.second_seed
    summary: dict = {"seed": options.seed, "tests": options.tests, "duration_s": options.duration,
                     "peaks": peaks.tolist(), "paper": PAPER, "params": options.param_set.name,
                     "fairness_targets": FAIRNESS, "plants": {}, "figures": [],
                     "second_seed": None if second is None else {"seed": second, "methods": list(SECOND_SEED_METHODS),
                                                                 "plants": {}}}
    example_case = SquareWaveCase(tuple(TABLE_I_PEAK), options.duration)
    jobs: list[Job] = []
    for plant in plants:
        jobs += _test_jobs(options, options.seed, METHODS, plant)
        jobs += [(method, example_case, plant, options.noise_seed(options.tests)) for method in METHODS]
        if second is not None and plant is plants[0]:  # the second seed on the first plant only (run time)
            jobs += _test_jobs(options, second, SECOND_SEED_METHODS, plant)
    results = iter(run_jobs(jobs, options.jobs, options.config(), progress))
    for plant in plants:
        runs = _collect(results, options.tests, METHODS)
        example: dict[str, SquareWaveRun] = {method: next(results) for method in METHODS}
        plant_summary = _plant_summary(runs)
        plant_summary["description"] = plant.describe()
        plant_summary["table_i_example"] = {m: r.summary() for m, r in example.items()}
        summary["plants"][plant.name] = plant_summary
        summary["figures"] += [
            _violin(runs, out / f"violin_{plant.name}.png", plant.name),
            _radial(runs, out / f"radial_part2_{plant.name}.png", plant.name),
            _example(example, out / f"example_error_{plant.name}.png", plant.name),
        ]
        log.info("squarewave %s: Part 2 improvement over HTIDKC %.1f %%", plant.name,
                 100 * plant_summary["part2_improvement_over_htidkc"])
        if second is not None and plant is plants[0]:
            summary["second_seed"]["plants"][plant.name] = _plant_summary(
                _collect(results, options.tests, SECOND_SEED_METHODS))
    return summary


def _violin(runs: dict[str, list[SquareWaveRun]], path, plant: str) -> str:
    fig, ax = figures.new(size=(8, 4.5))
    data, positions, colours = [], [], []
    for j, method in enumerate(METHODS):
        for k, part in enumerate(("part1", "part2")):
            data.append([getattr(r.metric, part) for r in runs[method]])
            positions.append(3 * j + k)
            colours.append("lightsteelblue" if k == 0 else "navy")
    parts = ax.violinplot(data, positions=positions, showmeans=True)
    for body, colour in zip(parts["bodies"], colours, strict=True):
        body.set_facecolor(colour)
        body.set_alpha(0.6)
    for pos, values in zip(positions, data, strict=True):
        ax.scatter(np.full(len(values), pos), values, s=8, color="k", zorder=3)
    ax.set_xticks([3 * j + 0.5 for j in range(len(METHODS))], METHODS)
    ax.set_ylabel("normalised base error, time average [-]")
    ax.set_title(f"Random square-wave tests ({plant} plant): Part 1 light, Part 2 dark")
    ax.grid(True, axis="y", alpha=0.3)
    return figures.save(fig, path)


def _radial(runs: dict[str, list[SquareWaveRun]], path, plant: str) -> str:
    fig, axes = figures.new(1, len(METHODS), size=(13, 4.5), subplot_kw={"projection": "polar"})
    vmax = max(r.metric.part2 for rs in runs.values() for r in rs)
    scatter = None
    for ax, method in zip(axes, METHODS, strict=True):
        theta = [peak_direction(np.array(r.case.peak)) for r in runs[method]]
        radius = [float(np.linalg.norm(np.array(r.case.peak) - EE_HOME_XY)) for r in runs[method]]
        values = [r.metric.part2 for r in runs[method]]
        scatter = ax.scatter(theta, radius, c=values, cmap="viridis", vmin=0.0, vmax=vmax, s=60)
        ax.set_rmin(2.0)
        ax.set_title(method)
    fig.colorbar(scatter, ax=list(axes), label="Part 2 normalised base error [-]", shrink=0.8)
    fig.suptitle(f"Part 2 error over the peak direction seen from the EE home position ({plant} plant)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    figures.plt.close(fig)
    return path.name


def _example(example: dict[str, SquareWaveRun], path, plant: str) -> str:
    fig, (ax_ee, ax_base) = figures.new(2, 1, size=(8, 6), sharex=True)
    for method, r in example.items():
        colour = figures.METHOD_COLOURS[method]
        ax_ee.plot(r.t, 1e3 * r.ee_error, color=colour, label=method)
        ax_base.plot(r.t, r.base_error, color=colour, label=method)
    ax_ee.set_ylabel("EE error [mm]")
    ax_base.set_ylabel("base error [m]")
    ax_base.set_xlabel("time [s]")
    for ax in (ax_ee, ax_base):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right")
    peak = next(iter(example.values())).case.peak
    ax_ee.set_title(f"Square wave, peak ({peak[0]:.4f}, {peak[1]:.4f}) m ({plant} plant)")
    return figures.save(fig, path)
