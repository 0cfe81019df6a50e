"""Item 1: SIGKILL of the supervisor left all its children running (parent 1), holding the router port;
the next ``htmpc-stack demo`` then reported the orphaned stack's progress and failed late with
"router exited with code 1", the cause only in router.log.

Now the children die with their supervisor (parent-death signal), and ``up``/``demo`` refuse at once,
with a clear sentence, to start on a router port that is taken.
"""

from __future__ import annotations

import os
import signal
import socket
import time

import pytest
from helpers import free_port

from htmpc_stack.processes import port_in_use
from htmpc_stack.profile import derive_profile

from .stack import SIM_PROFILE, Cli, assert_none_left, run_pids, short_profile

pytestmark = pytest.mark.slow

PLANT_AND_DRIVERS = ("router", "simplant", "ur10", "ridgeback", "mocap")


def test_children_die_with_a_killed_supervisor_and_a_taken_port_is_refused(tmp_path):
    # The sim stack without the controller and the planner (no compile): real nodes, real shutdown paths.
    profile = derive_profile(SIM_PROFILE, tmp_path / "sim-short.yaml", router=f"tcp/127.0.0.1:{free_port()}",
                             drop=("htmpc", "planner"))
    logs = tmp_path / "logs"
    up = Cli(tmp_path, "up", "up", "--profile", str(profile.path), "--log-dir", str(logs))
    pids: dict[str, int] = {}
    try:
        up.wait_output("stack up", timeout_s=180)
        pids = run_pids(logs, PLANT_AND_DRIVERS)
        assert all(os.getpgid(pid) == pid for pid in pids.values())  # each child leads its own group
        os.kill(up.pid, signal.SIGKILL)
        up.wait(10)
        assert_none_left(pids.values(), timeout_s=20)
        deadline = time.monotonic() + 10
        while port_in_use(profile.router) is not None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert port_in_use(profile.router) is None, "the router port is still held"
    finally:
        up.close()
        assert_none_left(pids.values())

    # A router port held by something else (an orphan, another program): refused before anything starts.
    with socket.socket() as squatter:
        squatter.bind(("127.0.0.1", 0))
        squatter.listen()
        port = squatter.getsockname()[1]
        taken = short_profile(tmp_path / "taken.yaml", {"a": {"module": "supervised_dummy"}}, [["a"]],
                              router=f"tcp/127.0.0.1:{port}")
        demo = Cli(tmp_path, "demo", "demo", "--profile", str(taken), "--log-dir", str(tmp_path / "logs2"))
        try:
            code = demo.wait(30)
        finally:
            demo.close()
    err = demo.err()
    assert code == 2, (demo.out(), err)
    assert f"tcp/127.0.0.1:{port} is already in use" in err and "nothing was started" in err, err
    assert "stack up" not in demo.out()
    assert not (tmp_path / "logs2" / "run.json").exists()  # no process was spawned
