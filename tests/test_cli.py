"""The command line as a user runs it."""

from __future__ import annotations

import json

import pytest

from htmpc.cli import build_parser, main


def test_help_explains_each_command(capsys):
    for argv in (["--help"], ["sim", "--help"], ["bench", "--help"]):
        with pytest.raises(SystemExit) as exc:
            build_parser().parse_args(argv)
        assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "square wave" in out and "IPOPT" in out and "--delta" in out


def test_sim_writes_summary_timeseries_and_plot(tmp_path, capsys):
    assert main(["sim", "--duration", "2", "--out", str(tmp_path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["steps"] == 20
    assert summary["fallbacks"] == 0
    assert summary["ee_error_mm"]["max"] < 20.0
    assert summary["solve_time_ms"]["total"]["median"] > 0
    series = json.loads((tmp_path / "timeseries.json").read_text())
    assert len(series["t"]) == 20 and len(series["q"][0]) == 9
    assert (tmp_path / "square_wave.png").stat().st_size > 10_000


def test_bad_option_is_a_clear_error(tmp_path, capsys):
    assert main(["sim", "--duration", "1", "--max-iter", "0", "--out", str(tmp_path)]) == 2
    assert "max_iter" in capsys.readouterr().err
