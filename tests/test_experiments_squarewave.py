"""A reduced square-wave experiment end to end: summary fields, figures, and reproducibility for a seed."""

from __future__ import annotations

import json

import pytest

from experiments.options import ExperimentOptions
from experiments.runner import run_experiment
from htmpc.errors import ConfigError

METHODS = {"HTMPC", "HTIDKC", "HTMPC_WPT", "HTMPC_EEW10"}


@pytest.fixture(scope="module")
def reduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("exp")
    options = ExperimentOptions(seed=5, tests=2, out=out, plant="both", duration=2.0)
    return out, run_experiment("squarewave", options), options


def test_summary_json_has_the_expected_fields(reduced):
    out, summary, _ = reduced
    written = json.loads((out / "squarewave" / "summary.json").read_text())
    assert written["tests"] == 2 and len(written["peaks"]) == 2
    for plant in ("ideal", "realistic"):
        p = written["plants"][plant]
        assert set(p["methods"]) == METHODS
        for stats in p["methods"].values():
            assert {"part1", "part2", "ee_error_mm"} <= set(stats)
            assert stats["part2"]["mean"] > 0 and stats["part1"]["std"] >= 0
        assert len(p["tests"]) == 2 * len(METHODS)
        assert "part2_improvement_over_htidkc" in p
    for name in written["figures"]:
        assert (out / "squarewave" / name).stat().st_size > 5_000


def _without_timing(tests: list[dict]) -> list[dict]:
    return [{k: v for k, v in t.items() if k != "solve_time_ms_median"} for t in tests]


def test_same_seed_same_numbers(reduced, tmp_path):
    _, first, options = reduced
    again = run_experiment("squarewave", ExperimentOptions(seed=options.seed, tests=2, out=tmp_path, plant="both",
                                                           duration=2.0))
    assert again["peaks"] == first["peaks"]
    for plant in ("ideal", "realistic"):
        assert _without_timing(again["plants"][plant]["tests"]) == _without_timing(first["plants"][plant]["tests"])


def _without_timings(plant: dict) -> dict:
    """A plant's summary without its wall-clock figures."""
    out = {k: v for k, v in plant.items() if k not in ("tests", "methods", "table_i_example")}
    out["tests"] = _without_timing(plant["tests"])
    out["methods"] = {m: {k: v for k, v in s.items() if k != "solve_time_ms_median"}
                      for m, s in plant["methods"].items()}
    out["table_i_example"] = {m: {k: v for k, v in s.items() if k != "solve_time_ms_median"}
                              for m, s in plant["table_i_example"].items()}
    return out


def test_a_process_pool_gives_the_numbers_of_the_sequential_run(reduced, tmp_path):
    _, pooled, options = reduced
    assert options.jobs == 2  # the default: the fixture ran in a pool of two processes
    sequential = run_experiment("squarewave", ExperimentOptions(seed=options.seed, tests=2, out=tmp_path, plant="both",
                                                                duration=2.0, jobs=1))
    for plant in ("ideal", "realistic"):
        assert _without_timings(sequential["plants"][plant]) == _without_timings(pooled["plants"][plant])


def test_jobs_must_be_a_positive_integer():
    with pytest.raises(ConfigError):
        ExperimentOptions(jobs=0)
