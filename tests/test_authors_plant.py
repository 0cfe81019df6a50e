"""The authors' plant loop: plans applied after their solve time, accelerations integrated at 100 Hz."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from experiments.plant import AUTHORS, AuthorsHTMPCLoop, PlantOptions, plants_named
from htmpc.errors import ConfigError
from htmpc.params import NQ, NU, RobotLimits
from htmpc.plan import Plan
from htmpc.sim import SimConfig, closed_loop
from htmpc.sqp import Timings


@dataclass
class _Status:
    timings: Timings
    fallback: str | None = None


@dataclass
class _Result:
    plan: Plan
    status: _Status


class _Config:
    limits = RobotLimits()


class _FakeController:
    """Plans a constant acceleration: +1 on joint 0 in the first step, -1 afterwards; 'solves' in 30 ms."""

    config = _Config()
    robot = None

    def __init__(self) -> None:
        self.calls = 0

    def step(self, t, x, tasks):
        sign = 1.0 if self.calls == 0 else -1.0
        self.calls += 1
        inputs = np.zeros((10, NU))
        inputs[:, 0] = sign
        return _Result(Plan(t, 0.1, np.zeros((11, 2 * NQ)), inputs), _Status(Timings(qp=0.03)))


def _run(delay):
    loop = AuthorsHTMPCLoop(_FakeController(), delay)  # type: ignore[arg-type]
    cfg = SimConfig(duration=0.2, control_period=0.1, command_period=0.01, trace=True)
    return closed_loop(loop, [], np.zeros(2 * NQ), cfg)


def test_velocity_commands_integrate_the_active_plan_and_switch_after_the_solve_time():
    result = _run(None)  # measured: 30 ms
    v = np.diff(result.trace_q[:, 0]) / 0.01  # velocity plant: q advances by dt v_cmd
    expected = []
    vc = 0.0
    for j in range(20):
        start = j * 0.01
        a = 1.0 if start < 0.1 + 0.03 - 1e-12 else -1.0
        vc += 0.01 * a
        expected.append(vc)
    np.testing.assert_allclose(v, expected, atol=1e-12)


def test_a_fixed_solve_delay_replaces_the_measured_one():
    fixed = np.diff(_run(0.05).trace_q[:, 0]) / 0.01
    measured = np.diff(_run(None).trace_q[:, 0]) / 0.01
    assert fixed[14] > measured[14]  # at 0.14-0.15 s the old (+1) plan still runs with the 50 ms delay


def test_plant_choices():
    assert [p.name for p in plants_named("all")] == ["ideal", "realistic", "authors"]
    assert plants_named("authors") == [AUTHORS]
    assert plants_named("authors", 0.063)[0].solve_delay_s == 0.063
    assert "63 ms" in plants_named("authors", 0.063)[0].describe()
    with pytest.raises(ConfigError):
        PlantOptions("authors", authors_loop=True, solve_delay_s=0.2)
    with pytest.raises(ConfigError):
        plants_named("nope")
