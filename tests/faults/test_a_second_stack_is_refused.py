"""Item 2: a second ``htmpc-stack up`` while one runs: its router died, but the first stack's liveliness
tokens passed its start-up gates, so it launched its processes onto the first stack's bus.

Now the second ``up`` refuses (another stack answers on the port), and a supervisor's gates count only
the tokens of its own run, even on a bus another stack shares.
"""

from __future__ import annotations

import os
import signal
import time

import pytest

from htmpc_stack.profile import load_profile
from htmpc_stack.supervisor import StartupError, Supervisor

from .stack import Cli, assert_none_left, run_pids, running, short_profile

pytestmark = pytest.mark.slow


def test_a_second_stack_is_refused_refused_and_gates_count_only_own_tokens(tmp_path):
    profile = short_profile(tmp_path / "a.yaml", {"a": {"module": "supervised_dummy"},
                                                  "b": {"module": "supervised_dummy"}}, [["a"], ["b"]])
    first = Cli(tmp_path, "first", "up", "--profile", str(profile), "--log-dir", str(tmp_path / "logs1"))
    pids: dict[str, int] = {}
    try:
        first.wait_output("stack up", timeout_s=120)
        pids = run_pids(tmp_path / "logs1", ("router", "a", "b"))

        second = Cli(tmp_path, "second", "up", "--profile", str(profile), "--log-dir", str(tmp_path / "logs2"))
        try:
            code = second.wait(30)
        finally:
            second.close()
        assert code == 2, (second.out(), second.err())
        assert "another stack answers on" in second.err() and "router" in second.err(), second.err()
        assert "stack up" not in second.out()
        assert not (tmp_path / "logs2" / "run.json").exists()

        # A supervisor sharing the first stack's bus (no router of its own) whose 'a' never comes alive:
        # the first stack's token for 'a' must not pass its gate.
        shared = short_profile(tmp_path / "shared.yaml", {
            "a": {"module": "fault_slow_node", "settings": {"start_delay_s": 120.0}},
        }, [["a"]], router=load_profile(profile).router, own_router=False)
        shared_profile = load_profile(shared)
        sup = Supervisor(shared_profile, tmp_path / "logs3", startup_timeout_s=5.0, stop_timeout_s=2.0)
        began = time.monotonic()
        with pytest.raises(StartupError) as exc:
            sup.start()
        assert exc.value.process == "a" and "not alive after 5 s" in str(exc.value)
        assert time.monotonic() - began < 30
        assert_none_left([p.pid for p in sup.processes.values() if p.pid is not None])

        assert all(running(pid) for pid in pids.values()), "the first stack lost a process"
        os.kill(first.pid, signal.SIGINT)
        assert first.wait(30) == 0, first.err()
    finally:
        first.close()
        assert_none_left(pids.values())
