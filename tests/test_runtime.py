"""The node runtime (clocks, inputs, runners) and the contract of the node logic modules: no bus, no clock."""

from __future__ import annotations

import ast
import math
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from htmpc_stack.runtime import (
    FakeClock,
    Input,
    InstantGate,
    LockstepRunner,
    Now,
    RealTimeRunner,
    SystemClock,
    runner_for,
)

REPO = Path(__file__).resolve().parents[1]
LOGIC_MODULES = [
    "htmpc_stack.runtime.logic",
    "htmpc_stack.runtime.schedule",
    "htmpc_stack.runtime.source_watch",
    "htmpc_stack.state_estimate",
    "htmpc.node.convert",
    "htmpc.node.faults",
    "htmpc.node.logic",
    "drivers.logic",
    "drivers.decimator",
    "drivers.watchdog",
    "mocap_bridge.logic",
    "mocap_bridge.capture",
    "planner.logic",
    "simplant.logic",
]
"""Node logic: inputs in, outputs out, time passed in. (The settings classes, e.g. htmpc.node.config, extend
htmpc_stack.node.NodeConfig and so reach the bus module; they are not logic.)"""
FORBIDDEN = {"zenoh", "time", "threading"}


def own_imports(module: str) -> set[str]:
    path = REPO / (module.replace(".", "/") + ".py")
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("module", LOGIC_MODULES)
def test_node_logic_imports_no_bus_no_clock_no_threads(module: str) -> None:
    assert not own_imports(module) & FORBIDDEN


def test_node_logic_does_not_load_the_bus() -> None:
    """Not even through the packages around it (the plant's logic may load MuJoCo: it is the plant's model)."""
    code = ("import sys\n" + "".join(f"import {m}\n" for m in LOGIC_MODULES)
            + "print(sorted(m for m in ('zenoh',) if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_fake_clock_moves_only_forward_and_only_when_told() -> None:
    clock = FakeClock(monotonic_s=5.0, wall_ns=1_000)
    assert (clock.monotonic_s(), clock.wall_ns()) == (5.0, 1_000)
    clock.advance(0.25)
    assert (clock.monotonic_s(), clock.wall_ns()) == (5.25, 250_001_000)
    assert Now.of(clock) == Now(5.25, 250_001_000)
    with pytest.raises(ValueError, match="forward"):
        clock.advance(-1.0)
    real = SystemClock()
    assert real.monotonic_s() <= real.monotonic_s() and real.wall_ns() > 0


def test_an_input_is_fresh_while_present_and_young_enough() -> None:
    assert not Input().fresh(1.0) and Input().age_s == math.inf and Input().received == 0
    assert Input("m", 0.2, 3).fresh(0.2) and not Input("m", 0.21, 3).fresh(0.2)
    current = Input.current("m")
    assert (current.message, current.age_s, current.received) == ("m", 0.0, 1)


def test_the_runner_is_the_one_real_time_or_lockstep_choice() -> None:
    realtime = runner_for(rate_hz=100.0, lockstep=False, waits_for_instants=True)
    assert isinstance(realtime, RealTimeRunner) and not realtime.blocking_publishers
    assert realtime.select(realtime=lambda: "rt", lockstep=lambda: "ls") == "rt"
    lockstep = runner_for(rate_hz=100.0, lockstep=True, waits_for_instants=True)
    assert isinstance(lockstep, LockstepRunner) and lockstep.blocking_publishers and lockstep.idle_period_s is None
    assert lockstep.select(realtime=lambda: "rt", lockstep=lambda: "ls") == "ls"
    idle = runner_for(rate_hz=100.0, lockstep=True, waits_for_instants=False)
    assert isinstance(idle, LockstepRunner) and idle.idle_period_s == pytest.approx(0.01)


def test_the_real_time_runner_counts_overruns_and_skips_instead_of_bursting() -> None:
    """On a fake clock that each tick advances: 10 ms ticks of 5 ms work, one of 25 ms."""
    clock = FakeClock()
    runner = RealTimeRunner(100.0, clock)
    starts: list[float] = []

    def tick() -> None:
        starts.append(clock.monotonic_s())
        clock.advance(0.025 if len(starts) == 3 else 0.005)

    def wait(timeout_s: float | None = None) -> bool:  # the schedule's wait: the clock moves to the due time
        clock.advance(timeout_s or 0.0)
        return False

    stop = threading.Event()
    stop.wait = wait  # type: ignore[method-assign]
    runner.run(tick, stop, lambda: len(starts) >= 6)
    assert runner.deadline_misses == 1
    # Ticks due every 10 ms; the 25 ms tick (due at 20 ms) ends at 45 ms: 30 and 40 are skipped, 50 is next.
    assert starts == pytest.approx([0.0, 0.01, 0.02, 0.05, 0.06, 0.07])


def test_the_lockstep_runner_runs_back_to_back_and_the_gate_wakes_on_notify() -> None:
    ticks: list[int] = []
    LockstepRunner().run(lambda: ticks.append(1), threading.Event(), lambda: len(ticks) >= 5)
    assert len(ticks) == 5
    state = {"ready": False, "stopping": False}
    gate = InstantGate(lambda: state["stopping"])
    assert not gate.wait(lambda: state["ready"], 0.01)  # timed out

    def arrive() -> None:
        state["ready"] = True
        gate.notify()

    timer = threading.Timer(0.01, arrive)
    timer.start()
    assert gate.wait(lambda: state["ready"], 10.0)
    timer.join()
    state["ready"], state["stopping"] = False, True
    assert not gate.wait(lambda: state["ready"], 10.0)  # stopping: returns at once
