"""The ``htmpc experiments`` command line."""

from __future__ import annotations

import json

import pytest

from experiments.cli import EXPERIMENT_NAMES, add_experiments_command, main
from htmpc import cli as htmpc_cli


def build_parser():
    return htmpc_cli.build_parser((add_experiments_command,))


def test_parses_every_experiment_and_option():
    for name in EXPERIMENT_NAMES:
        args = build_parser().parse_args(["experiments", name, "--seed", "3", "--tests", "4", "--out", "x", "--json"])
        assert (args.name, args.seed, args.tests, args.out, args.json) == (name, 3, 4, "x", True)
    assert build_parser().parse_args(["experiments", "squarewave"]).plant == "both"


def test_unknown_experiment_is_refused():
    with pytest.raises(SystemExit):
        build_parser().parse_args(["experiments", "nope"])


def test_bad_option_is_a_clear_error(tmp_path, capsys):
    assert main(["experiments", "squarewave", "--tests", "0", "--out", str(tmp_path)]) == 2
    assert "tests" in capsys.readouterr().err


def test_lexcst_runs_short_and_prints_json(tmp_path, capsys):
    assert main(["experiments", "lexcst", "--duration", "1", "--plant", "ideal", "--out", str(tmp_path),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary["plants"]["ideal"]["table_i"]) == {"cost_low", "cost_high", "box_low", "box_high", "box_zero"}
    assert (tmp_path / "lexcst" / "summary.json").exists()
