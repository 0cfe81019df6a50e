"""The headline replay test: a lockstep run recorded, its sources replayed into a fresh controller, the same
commands.

1. The whole stack in lockstep (profiles/lockstep.yaml, the short mission) with the recorder: recording A.
2. Only the router, the recorder and a fresh controller (htmpc, lockstep); ``htmpc-stack replay A --only
   state/,mocap/,plan/ --speed max`` stands in for the plant, the drivers, the motion capture and the
   planner, waiting for the controller's step request of each instant before the next instant's inputs:
   recording B.
3. ``compare`` on ``cmd/arm/joint_velocity`` and ``cmd/base/twist`` up to the end of the mission: every
   command of A at the same stamp in B, within 1e-9.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from helpers import free_port

from htmpc_stack.keys import Keys
from htmpc_stack.messages import PlanProgress, decode
from htmpc_stack.profile import Profile, derive_profile, load_profile
from htmpc_stack.profile_recorder import recording_files, recording_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.supervisor import Supervisor
from recordings.compare import compare_recordings, parse_tolerances
from recordings.source import iter_recorded, read_summary
from stack_cli.main import main
from stack_cli.monitor import MissionMonitor

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parent.parent
SHORT_MISSION = Path(__file__).parent / "fixtures" / "short_mission.yaml"
SOURCES = ("simplant", "ur10", "ridgeback", "mocap", "planner")
"""What the replay stands in for in the second run."""
INSTANT_NS = 10_000_000
COMMANDS = ("cmd/arm/joint_velocity", "cmd/base/twist")


def _profile(tmp_path: Path, tag: str, *, drop: tuple[str, ...] = ()) -> tuple[Profile, str]:
    router = f"tcp/127.0.0.1:{free_port()}"
    base = derive_profile(packaged_profile("lockstep"), tmp_path / f"{tag}.yaml", router=router,
                          settings={"planner": {"mission": str(SHORT_MISSION)}}, drop=drop)
    # The recorder declared in the file, with its own folder and without the Foxglove channels.
    raw = yaml.safe_load(base.path.read_text())
    raw["processes"]["recorder"] = {"module": "recordings.recorder",
                                    "settings": {"dir": str(tmp_path / f"rec-{tag}"), "foxglove": False}}
    raw["groups"].insert(1, ["recorder"])
    path = tmp_path / f"{tag}-recorded.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    profile = load_profile(path)
    assert recording_profile(profile, record=True) is profile  # what up/demo run: this recorder, no other
    return profile, router


def _one_recording(profile: Profile, run_id: str) -> Path:
    files = recording_files(profile, run_id)
    assert len(files) == 1, files
    return files[0]


def test_replayed_sources_give_a_fresh_controller_the_same_commands(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("HTMPC_RECORD_DIR", raising=False)
    # 1. The original lockstep run, recorded.
    profile, _ = _profile(tmp_path, "original")
    supervisor = Supervisor(profile, tmp_path / "logs-original", startup_timeout_s=240)
    supervisor.start()
    try:
        monitor = MissionMonitor(supervisor)
        try:
            assert supervisor.run_until(lambda: monitor.done, timeout_s=240), (monitor.summary(), supervisor.reports)
        finally:
            monitor.close()
    finally:
        supervisor.stop()
    assert supervisor.failure is None, supervisor.reports
    original = _one_recording(profile, supervisor.run_id)

    keys = Keys(profile.robot)
    done = next(m for m in iter_recorded(original, [keys.plan_progress]) if decode(m.data, PlanProgress).done)
    done_ns = decode(done.data, PlanProgress).stamp_ns
    summary = read_summary(original)
    end_s = (done.log_time_ns - summary.start_ns) / 1e9  # replay up to the end of the mission

    # 2. A fresh controller alone; the replay stands in for its sources.
    profile2, router2 = _profile(tmp_path, "replayed", drop=SOURCES)
    assert {name for group in profile2.groups for name in group} == {"router", "recorder", "htmpc"}
    supervisor2 = Supervisor(profile2, tmp_path / "logs-replayed", startup_timeout_s=240)
    supervisor2.start()
    try:
        status = main(["replay", str(original), "--only", "state/,mocap/,plan/", "--speed", "max",
                       "--end", f"{end_s:.9f}", "--router", router2, "--lockstep-wait", "120"])
        err = capsys.readouterr().err
        assert status == 0, err
        assert "lockstep (waits for the live stack's step requests)" in err
    finally:
        supervisor2.stop()
    assert supervisor2.failure is None, supervisor2.reports
    replayed = _one_recording(profile2, supervisor2.run_id)

    # 3. The commands, stamp by stamp, up to the mission's end, within 1e-9: up to two instants before it (its window
    # may be the last message replayed, and the fresh controller, stopped with the replay, commands zero at the last
    # instant it served, which may be the one before the end).
    last_ns = done_ns - 2 * INSTANT_NS
    stamps = (None, last_ns)
    # source_stamp_ns is provenance (the newest state sample when the plan was made): on a loaded machine it may be
    # the previous instant's with the same state values, so it is allowed one instant; the commands are not.
    report = compare_recordings(original, replayed, topics=COMMANDS, stamps=stamps,
                                tolerances=parse_tolerances([f"source_stamp_ns={INSTANT_NS}"]))
    assert report.ok, json.dumps(report.to_json(), indent=2)
    arm = report.keys[keys.cmd_arm_joint_velocity]
    assert arm.matched > 100 and arm.unmatched_a == arm.unmatched_b == 0
    assert arm.fields["qd[0]"].pairs == arm.matched
    assert report.keys[keys.cmd_base_twist].matched > 100
    # The command line says the same.
    assert main(["compare", str(original), str(replayed), "--topics", ",".join(COMMANDS),
                 "--stamps", f":{last_ns}", "--tol", "qd=1e-9"]) == 0
    out = capsys.readouterr().out
    assert "SAME within tolerances (2 keys)" in out
