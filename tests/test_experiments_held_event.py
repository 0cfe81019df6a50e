"""experiments.held_event: the held EE of an instruction, at the controller's delta and at the planner's."""

from __future__ import annotations

from experiments.held_event import main, run_held
from planner.mission import HELD_LEX_SCALE


def test_the_held_ee_stays_within_its_tolerance_at_the_planners_scale_and_the_mission_finishes():
    wide, tight = run_held(1.0, hold_s=4.0), run_held(HELD_LEX_SCALE, hold_s=4.0)
    assert tight.max_ee_error_m < 0.02 < wide.max_ee_error_m, (wide, tight)
    start, end = tight.base_to_standoff_m
    assert end < start - 0.1, tight  # the base advanced while the EE was held
    assert wide.finished_at_s is not None and tight.finished_at_s is not None


def test_the_command_prints_both_rows(capsys):
    assert main(["--hold", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split()[:3] == ["lex_scale", "max", "EE"]
    assert [line.split()[0] for line in lines[2:]] == ["1", f"{HELD_LEX_SCALE:g}"]
