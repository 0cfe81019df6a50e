"""The supervisor with real processes: gating on liveliness, failure naming, restarts, shutdown order."""

from __future__ import annotations

import json
import os
import re
import textwrap
from pathlib import Path

import pytest
from helpers import free_port

from htmpc_stack.profile import load_profile
from htmpc_stack.supervisor import StartupError, Supervisor

FIXTURES = Path(__file__).parent / "fixtures"


@pytest.fixture(autouse=True)
def fixture_path(monkeypatch):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(FIXTURES), os.environ.get("PYTHONPATH", "")]))


def write_profile(tmp_path: Path, processes: str, groups: str) -> Path:
    path = tmp_path / "profile.yaml"
    path.write_text(textwrap.dedent(f"""\
        robot: testbot
        router: tcp/127.0.0.1:{free_port()}
        lease_ms: 1000
        groups: {groups}
        processes:
          router: {{module: htmpc_stack.router}}
        """) + textwrap.indent(textwrap.dedent(processes), "  "))
    return path


def stop_time(log: Path) -> float:
    match = re.search(r"stopped at (\d+\.\d+)", log.read_text())
    assert match, log.read_text()
    return float(match.group(1))


def test_groups_start_in_order_and_stop_in_reverse(tmp_path):
    profile = load_profile(write_profile(tmp_path, """\
        a: {module: supervised_dummy}
        b: {module: supervised_dummy}
        c: {module: supervised_dummy}
        """, "[[router], [a, b], [c]]"))
    sup = Supervisor(profile, tmp_path / "logs", startup_timeout_s=60)
    sup.start()
    try:
        assert all(p.alive for p in sup.processes.values())
        pids = {name: p.pid for name, p in sup.processes.items()}
    finally:
        sup.stop()
    assert all(p.exited() is not None for p in sup.processes.values())
    assert stop_time(sup.processes["c"].log_path) < stop_time(sup.processes["a"].log_path)
    assert stop_time(sup.processes["c"].log_path) < stop_time(sup.processes["b"].log_path)
    assert len(set(pids.values())) == 4


def test_failed_start_names_the_process_and_stops_the_others(tmp_path):
    profile = load_profile(write_profile(tmp_path, """\
        good: {module: supervised_dummy}
        broken: {module: supervised_dummy, settings: {fail_at_start: true}}
        """, "[[router], [good], [broken]]"))
    sup = Supervisor(profile, tmp_path / "logs", startup_timeout_s=60)
    with pytest.raises(StartupError) as exc:
        sup.start()
    assert exc.value.process == "broken"
    assert "configured to fail at start" in str(exc.value)
    assert all(p.exited() is not None for p in sup.processes.values())


def test_crashed_process_is_restarted_with_backoff_then_given_up(tmp_path):
    profile = load_profile(write_profile(tmp_path, """\
        flaky: {module: supervised_dummy, restart: {max_restarts: 1, backoff_s: 0.2},
                settings: {exit_after_s: 0.5}}
        """, "[[router], [flaky]]"))
    sup = Supervisor(profile, tmp_path / "logs", startup_timeout_s=60)
    sup.start()
    try:
        assert not sup.run_until(lambda: False, timeout_s=20)
    finally:
        sup.stop()
    assert sup.processes["flaky"].restarts == 1
    assert "restart 1/1" in " ".join(sup.reports)
    assert "may not be restarted again" in sup.failure


def test_hardware_process_is_never_restarted(tmp_path):
    profile = load_profile(write_profile(tmp_path, """\
        arm: {module: supervised_dummy, hardware: true, restart: {max_restarts: 5},
              settings: {exit_after_s: 0.3}}
        """, "[[router], [arm]]"))
    sup = Supervisor(profile, tmp_path / "logs", startup_timeout_s=60)
    sup.start()
    try:
        assert not sup.run_until(lambda: False, timeout_s=20)
    finally:
        sup.stop()
    assert sup.processes["arm"].restarts == 0
    assert "(hardware)" in sup.failure and "not restarted" in sup.failure


def test_shutdown_escalates_when_sigint_is_ignored(tmp_path):
    profile = load_profile(write_profile(tmp_path, """\
        stubborn: {module: supervised_dummy, settings: {ignore_sigint: true}}
        """, "[[router], [stubborn]]"))
    sup = Supervisor(profile, tmp_path / "logs", startup_timeout_s=60, stop_timeout_s=1.0)
    sup.start()
    sup.stop()
    assert sup.processes["stubborn"].exited() is not None


def test_tokens_carry_the_run_id_and_each_child_leads_its_own_process_group(tmp_path):
    profile = load_profile(write_profile(tmp_path, """\
        a: {module: supervised_dummy}
        """, "[[router], [a]]"))
    sup = Supervisor(profile, tmp_path / "logs", startup_timeout_s=60)
    keys = sup.keys
    assert keys.alive("a", sup.run_id) == f"{keys.alive('a')}/{sup.run_id}"
    assert keys.node_of_run(keys.alive("a", sup.run_id), sup.run_id) == "a"
    with pytest.raises(ValueError):
        keys.node_of_run(keys.alive("a", "rother"), sup.run_id)
    with pytest.raises(ValueError):
        keys.node_of_run(keys.alive("a"), sup.run_id)
    sup.start()
    try:
        run = json.loads((tmp_path / "logs" / "run.json").read_text())
        assert run["run_id"] == sup.run_id and run["supervisor_pid"] == os.getpid()
        assert run["processes"] == {name: p.pid for name, p in sup.processes.items()}
        assert all(os.getpgid(pid) == pid for pid in run["processes"].values())
    finally:
        sup.stop()
    assert all(p.exited() is not None for p in sup.processes.values())
