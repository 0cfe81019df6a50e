"""Compare (recordings/compare.py, ``htmpc-stack compare``): identical recordings pass, a perturbed field beyond
its tolerance fails naming the key and the field, missing keys and messages are reported."""

from __future__ import annotations

import pytest
from recording_files import KEYS, T0, arm_command, mission_recording, window, write_recording

from recordings.compare import DEFAULT_TOLERANCE, compare_recordings, flatten, parse_tolerances
from stack_cli.main import main


def test_identical_recordings_are_the_same(tmp_path, capsys):
    a = mission_recording(tmp_path / "a.mcap")
    b = mission_recording(tmp_path / "b.mcap")
    report = compare_recordings(a, b)
    assert report.ok
    assert report.keys[KEYS.cmd_arm_joint_velocity].matched == 20
    assert report.keys[KEYS.cmd_arm_joint_velocity].fields["qd[0]"].max_abs == 0.0
    assert not any(k.startswith("/foxglove/") for k in report.keys)
    assert main(["compare", str(a), str(b)]) == 0
    assert "SAME within tolerances" in capsys.readouterr().out


def test_a_perturbed_field_beyond_tolerance_fails_naming_key_and_field(tmp_path, capsys):
    a = mission_recording(tmp_path / "a.mcap")
    b = mission_recording(tmp_path / "b.mcap", perturb=1e-6)
    report = compare_recordings(a, b)
    assert not report.ok
    diff = report.keys[KEYS.cmd_arm_joint_velocity]
    assert diff.fields["qd[0]"].max_abs > DEFAULT_TOLERANCE
    assert diff.fields["qd[0]"].rms == pytest.approx(diff.fields["qd[0]"].max_abs / 20 ** 0.5)  # 1 pair of 20
    assert diff.failures == [f"qd[0]: max |diff| {diff.fields['qd[0]'].max_abs:.3g} > tolerance 1e-09"]
    assert all(d.ok for key, d in report.keys.items() if key != KEYS.cmd_arm_joint_velocity)
    assert main(["compare", str(a), str(b)]) == 1
    out = capsys.readouterr().out
    assert "DIFFERENT" in out and f"{KEYS.cmd_arm_joint_velocity}: qd[0]: max |diff|" in out
    # Within a looser tolerance: the same.
    assert main(["compare", str(a), str(b), "--tol", "qd=1e-5"]) == 0
    assert main(["compare", str(a), str(b), "--tol", "cmd/arm/joint_velocity:qd[0]=1e-5"]) == 0
    assert main(["compare", str(a), str(b), "--tol", "cmd/base/twist:qd=1e-5"]) == 1  # another key's
    capsys.readouterr()


def test_missing_keys_and_messages_are_reported(tmp_path, capsys):
    a = mission_recording(tmp_path / "a.mcap")
    b = mission_recording(tmp_path / "b.mcap", drop_key=KEYS.cmd_base_twist)
    report = compare_recordings(a, b)
    assert not report.ok and report.keys[KEYS.cmd_base_twist].missing_in == "B"
    assert main(["compare", str(a), str(b), "--topics", "cmd/arm/joint_velocity"]) == 0
    assert main(["compare", str(a), str(b), "--topics", "cmd/base/twist"]) == 1
    assert "missing in B" in capsys.readouterr().out
    short = mission_recording(tmp_path / "short.mcap", n=15)
    report = compare_recordings(a, short, topics=["cmd/arm/joint_velocity"])
    diff = report.keys[KEYS.cmd_arm_joint_velocity]
    assert (diff.matched, diff.unmatched_a, diff.unmatched_b, report.ok) == (15, 5, 0, False)
    # --overlap: messages stamped outside the span both cover are edges, not missing.
    report = compare_recordings(a, short, topics=["cmd/arm/joint_velocity"], overlap=True)
    assert report.ok and report.keys[KEYS.cmd_arm_joint_velocity].outside_overlap == 5


def test_messages_sharing_a_stamp_are_matched_in_order(tmp_path):
    entries_a = [(KEYS.cmd_arm_joint_velocity, arm_command(T0, 0, qd0=0.1), T0),
                 (KEYS.cmd_arm_joint_velocity, arm_command(T0, 1, qd0=0.2), T0 + 1)]
    entries_b = [(key, message, log) for key, message, log in entries_a]
    a, b = write_recording(tmp_path / "a.mcap", entries_a), write_recording(tmp_path / "b.mcap", entries_b)
    assert compare_recordings(a, b).ok
    swapped = [(key, message, log) for (key, message, _), (_, _, log) in zip(entries_a[::-1], entries_a, strict=True)]
    c = write_recording(tmp_path / "c.mcap", swapped)  # the same messages, received the other way round
    assert not compare_recordings(a, c).ok


def test_nested_arrays_and_strings(tmp_path):
    fields = dict(flatten(window(T0).to_json()))
    assert fields["tasks[1].reference.points[0][2]"] == 0.8 and fields["tasks[0].id"] == "base_forward"
    assert "stamp_ns" not in fields and "seq" not in fields
    w = window(T0)
    other = type(w)(stamp_ns=T0, seq=0, l_o=0, tasks=w.tasks[:1])
    a = write_recording(tmp_path / "a.mcap", [(KEYS.plan_tasks, w, T0)])
    b = write_recording(tmp_path / "b.mcap", [(KEYS.plan_tasks, other, T0)])
    failures = compare_recordings(a, b).keys[KEYS.plan_tasks].failures
    assert failures and failures[0].startswith("tasks: 1 mismatches (length 2 vs 1)")


def test_bad_tolerances_and_files(tmp_path, capsys):
    for bad in ("qd", "qd=-1", "=1", "qd=x"):
        try:
            parse_tolerances([bad])
        except ValueError as exc:
            assert "FIELD=VALUE" in str(exc)
        else:
            raise AssertionError(bad)
    a = mission_recording(tmp_path / "a.mcap", n=3)
    assert main(["compare", str(a), str(tmp_path / "none.mcap")]) == 2
    assert "no such recording" in capsys.readouterr().err
    assert main(["compare", str(a), str(a), "--tol", "qd"]) == 2
