"""Item 10: the output. Nothing was printed during the first-run compile; start-up errors quoted log
lines of earlier runs; the demo printed base tasks' last error without their tolerance, "controller: 0
deadline misses" beside "htmpc: 25", and "0/None tasks" for ``--timeout -1``; ``bench --duration -1`` and
``htmpc sim --noise nan`` ran silently.
"""

from __future__ import annotations

import logging
import os
import re
import signal
import time

import pytest

from htmpc.cli import main as htmpc_main
from htmpc_stack.messages import ControllerStatus, NodeStatus, PlanProgress, Task, TaskReference, TaskWindow
from htmpc_stack.profile import load_profile
from htmpc_stack.supervisor import PROGRESS_LOGGER, StartupError, Supervisor
from stack_cli.main import main as stack_main
from stack_cli.monitor import MissionMonitor
from stack_cli.report import format_summary

from .stack import Cli, assert_none_left, run_pids, short_profile


@pytest.mark.slow
def test_startup_progress_on_the_console_and_fresh_logs_per_run(tmp_path):
    profile = short_profile(tmp_path / "p.yaml", {
        "slow": {"module": "fault_slow_node", "settings": {"start_delay_s": 1.0,
                                                           "start_message": "compiling fake_qp (1 kB of C)"}},
    }, [["slow"]])
    logs = tmp_path / "logs"
    runs = []
    for tag in ("first", "second"):
        up = Cli(tmp_path, tag, "up", "--profile", str(profile), "--log-dir", str(logs))
        pids: dict[str, int] = {}
        try:
            up.wait_output("stack up", timeout_s=120)
            pids = run_pids(logs, ("router", "slow"))
            os.kill(up.pid, signal.SIGINT)
            assert up.wait(30) == 0, up.err()
        finally:
            up.close()
            assert_none_left(pids.values())
        err = up.err()
        for line in ("starting router...", "router up (", "starting slow...", "slow: compiling fake_qp",
                     "slow up ("):
            assert line in err, err
        match = re.search(r"run (r[0-9a-f]{12})", up.out())
        assert match, up.out()
        runs.append(match.group(1))
    current, previous = (logs / "slow.log").read_text(), (logs / "slow.log.1").read_text()
    assert runs[1] in current and runs[0] not in current
    assert runs[0] in previous and runs[1] not in previous


@pytest.mark.slow
def test_startup_error_quotes_only_this_run_and_long_waits_are_reported(tmp_path, caplog):
    caplog.set_level(logging.INFO, logger=PROGRESS_LOGGER)
    profile = load_profile(short_profile(tmp_path / "p.yaml", {
        "slow": {"module": "fault_slow_node", "settings": {"start_delay_s": 2.5}},
        "broken": {"module": "supervised_dummy", "settings": {"fail_at_start": True}},
    }, [["slow"], ["broken"]]))
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "broken.log").write_text("Traceback of an EARLIER RUN\nOldError: not this run's cause\n")
    sup = Supervisor(profile, logs, startup_timeout_s=60, progress_period_s=1.0)
    with pytest.raises(StartupError) as exc:
        sup.start()
    assert_none_left([p.pid for p in sup.processes.values() if p.pid is not None])
    assert "configured to fail at start" in str(exc.value)
    assert "EARLIER RUN" not in str(exc.value) and "OldError" not in str(exc.value)
    assert "EARLIER RUN" in (logs / "broken.log.1").read_text()
    assert "still waiting for slow" in caplog.text, caplog.text


class _Subscriber:
    def undeclare(self) -> None:
        pass


class _Session:
    def declare_subscriber(self, *_args):
        return _Subscriber()


class _Supervisor:
    """What MissionMonitor needs of a supervisor: the robot and a session."""

    class profile:  # noqa: N801
        robot = "mm1"

    session = _Session()


def test_demo_summary_shows_tolerances_and_named_deadline_misses():
    stamp = {"stamp_ns": time.time_ns(), "seq": 0}
    monitor = MissionMonitor(_Supervisor())  # type: ignore[arg-type]
    base = Task(id="base_to_person_1", kind="base", reference=TaskReference.waypoint((0.0, 1.2)), tolerance_m=0.8,
                hold_s=0.0)
    ee = Task(id="person_1", kind="ee", reference=TaskReference.waypoint((0.0, 2.0, 0.8)), tolerance_m=0.02, hold_s=1.0)
    monitor._window(TaskWindow(**stamp, l_o=0, tasks=(base, ee)))
    monitor._status(ControllerStatus(**stamp, solve_time_ms=2.0, window_ids=("base_to_person_1", "person_1"),
                                     task_errors_m=(0.816, 0.5), fallback_count=0, last_fallback=None,
                                     deadline_misses=0))
    monitor._node(NodeStatus(**stamp, node="htmpc", state="running", rate_hz=100.0, deadline_misses=25,
                             dropped_messages=0))
    monitor._node(NodeStatus(**stamp, node="ur10", state="running", rate_hz=125.0, deadline_misses=0,
                             dropped_messages=0))
    monitor._progress(PlanProgress(**stamp, l_o=1, n_tasks=2, task_id="person_1", held_s=0.0, elapsed_s=12.0))
    summary = monitor.summary()
    text = "\n".join(format_summary(summary))
    base_line = next(line for line in text.splitlines() if "base_to_person_1" in line)
    assert "816.0 mm" in base_line and "800.0 mm" in base_line and base_line.rstrip().endswith(" done")
    ee_line = next(line for line in text.splitlines() if line.strip().startswith("person_1"))
    assert "20.0 mm" in ee_line and "not done" in ee_line
    assert "htmpc 25 in its 100 Hz command loop, 0 in its control thread" in text
    assert "NodeStatus" in text and "ControllerStatus" in text
    assert "0 deadline misses" not in text
    assert "1/2 tasks" in text
    assert summary.deadline_misses["htmpc"] == {"loop": 25, "loop_rate_hz": 100.0, "control_thread": 0}

    nothing = MissionMonitor(_Supervisor())  # type: ignore[arg-type]
    assert "0/? tasks" in format_summary(nothing.summary())[0]


@pytest.mark.parametrize("main, argv, option", [
    (stack_main, ["demo", "--timeout", "-1"], "--timeout"),
    (stack_main, ["up", "--startup-timeout", "0"], "--startup-timeout"),
    (stack_main, ["bench", "--duration", "-1"], "--duration"),
    (stack_main, ["bench", "--control-rate", "nan"], "--control-rate"),
    (htmpc_main, ["sim", "--noise", "nan"], "--noise"),
    (htmpc_main, ["sim", "--duration", "-2"], "--duration"),
    (htmpc_main, ["sim", "--peak", "inf", "0"], "--peak"),
    (htmpc_main, ["sim", "--delay", "-1"], "--delay"),
])
def test_bad_numbers_are_refused_with_a_clear_error(main, argv, option, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {option}" in err and ("not a finite number" in err or "not an integer" in err), err
