"""Item 4: Ctrl-C during start-up (while the controller compiles) was ignored until the stack was up.

Now SIGINT at any moment of the start-up stops what has started and exits at once (status 130). The
slow process stands in for the controller's first build: it takes long to declare its token.
"""

from __future__ import annotations

import os
import signal
import time

import pytest

from .stack import Cli, assert_none_left, run_pids, running, short_profile

pytestmark = pytest.mark.slow


def test_ctrl_c_while_a_process_is_still_starting(tmp_path):
    profile = short_profile(tmp_path / "p.yaml", {
        "slow": {"module": "fault_slow_node", "settings": {"start_delay_s": 300.0,
                                                           "start_message": "compiling fake_qp (1 kB of C)"}},
        "after": {"module": "supervised_dummy"},
    }, [["slow"], ["after"]])
    logs = tmp_path / "logs"
    up = Cli(tmp_path, "up", "up", "--profile", str(profile), "--log-dir", str(logs))
    pids: dict[str, int] = {}
    try:
        up.wait_output("slow: compiling fake_qp", timeout_s=120, stream="err")  # it is mid-"build"
        pids = run_pids(logs, ("router", "slow"))
        assert running(pids["slow"])
        began = time.monotonic()
        os.kill(up.pid, signal.SIGINT)  # what the terminal sends on Ctrl-C
        code = up.wait(30)
        elapsed = time.monotonic() - began
    finally:
        up.close()
        assert_none_left(pids.values())
    assert code == 130, (up.out(), up.err())
    assert "start-up interrupted by SIGINT" in up.err(), up.err()
    assert "stack up" not in up.out()
    assert "after" not in pids
    assert elapsed < 20, f"took {elapsed:.1f} s to stop"
