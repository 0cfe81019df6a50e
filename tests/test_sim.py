"""The shared closed loop: the same traces as the two former loops, delay, early stop and yaw wrap."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from htmpc.config import HTMPCConfig, QPSettings
from htmpc.controller import HTMPC
from htmpc.errors import ConfigError
from htmpc.htidkc import HTIDKC
from htmpc.htidkc_sim import HTIDKCLoop, VelocityPlant, simulate_htidkc
from htmpc.model import RobotModel
from htmpc.params import NQ
from htmpc.sim import HTMPCLoop, LoopStep, SimConfig, SimResult, closed_loop, home_state, simulate, square_wave_tasks
from htmpc.sqp import Timings

# Numbers of the loops before they were merged (htmpc.sim.simulate and htmpc.htidkc_sim.simulate_htidkc at
# c1b4e5b) on the runs below: 1 s, 1 mm noise (seed 3), one period of delay, the base step at 0.5 s.
BEFORE = {
    "HTMPC": {"x": 44.43959013356313, "errors": 10.1264760104452, "trace_q": 449.3244187547394,
              "last_q": [0.00606963208600399, -0.02569029261665402, 0.0036872376714416973, 1.5849109447861864,
                         -0.7871323468588963, 1.5730641409904669, -0.7838615241766688, 1.5664694605189557,
                         1.3088209226284364]},
    "HTIDKC": {"x": 222.9056988901038, "errors": 54.58838983092011, "trace_q": 451.000481220334,
               "last_q": [0.06292097192963197, -0.2434840750081953, 0.09995051476000817, 1.6477288844421505,
                          -0.805637673459445, 1.6009210216756733, -0.7829788349223612, 1.5548990717854436,
                          1.3100441012155788]},
}
NOISY: dict[str, Any] = {"duration": 1.0, "noise_std": 1e-3, "delay_steps": 1, "seed": 3, "trace": True}


@pytest.fixture(scope="module")
def htmpc() -> HTMPC:
    return HTMPC(HTMPCConfig(qp=QPSettings()))  # Clarabel, the QP solver of the former loops' numbers


@pytest.fixture(scope="module")
def htidkc() -> HTIDKC:
    return HTIDKC()


def _run(name: str, htmpc: HTMPC, htidkc: HTIDKC, until: Callable[[], bool] | None = None) -> SimResult:
    if name == "HTMPC":
        htmpc.reset()
        cfg = SimConfig(**NOISY)
        return simulate(htmpc, square_wave_tasks(htmpc, switch_time=0.5), home_state(htmpc), cfg, until=until)
    htidkc.reset()
    cfg = SimConfig(control_period=0.02, command_period=0.01, **NOISY)
    return simulate_htidkc(htidkc, square_wave_tasks(htidkc, switch_time=0.5), home_state(htidkc), cfg,
                           until=until)


@pytest.mark.parametrize("name", ["HTMPC", "HTIDKC"])
def test_the_shared_loop_reproduces_the_former_loops(name, htmpc, htidkc):
    res = _run(name, htmpc, htidkc)
    before = BEFORE[name]
    assert res.x.sum() == pytest.approx(before["x"], rel=1e-9, abs=1e-9)
    assert res.errors.sum() == pytest.approx(before["errors"], rel=1e-9, abs=1e-9)
    assert res.trace_q is not None and res.trace_t is not None
    assert res.trace_q.sum() == pytest.approx(before["trace_q"], rel=1e-9, abs=1e-9)
    np.testing.assert_allclose(res.trace_q[-1], before["last_q"], rtol=1e-9, atol=1e-9)
    assert res.task_names == ["ee", "base"] and not any(res.fallbacks)
    # One period of delay: nothing moves before the first command arrives.
    n_sub = round((0.1 if name == "HTMPC" else 0.02) / 0.01)
    np.testing.assert_array_equal(res.trace_q[: n_sub + 1], np.tile(home_state(htmpc)[:NQ], (n_sub + 1, 1)))
    assert not np.array_equal(res.trace_q[n_sub + 1], res.trace_q[0])
    np.testing.assert_allclose(np.diff(res.trace_t), 0.01)


def test_the_entry_points_are_the_shared_loop_with_an_adapter(htmpc, htidkc):
    cfg = SimConfig(duration=0.3)
    htmpc.reset()
    direct = closed_loop(HTMPCLoop(htmpc), square_wave_tasks(htmpc), home_state(htmpc), cfg)
    htmpc.reset()
    np.testing.assert_array_equal(direct.x, simulate(htmpc, square_wave_tasks(htmpc), home_state(htmpc), cfg).x)
    cfg = SimConfig(duration=0.3, control_period=0.02)
    htidkc.reset()
    direct = closed_loop(HTIDKCLoop(htidkc), square_wave_tasks(htidkc), home_state(htidkc), cfg)
    htidkc.reset()
    np.testing.assert_array_equal(direct.x,
                                  simulate_htidkc(htidkc, square_wave_tasks(htidkc), home_state(htidkc), cfg).x)


@pytest.mark.parametrize("name", ["HTMPC", "HTIDKC"])
def test_until_ends_the_run_early_for_either_controller(name, htmpc, htidkc):
    calls: list[float] = []

    def after_three() -> bool:
        calls.append(1.0)
        return len(calls) >= 3

    res = _run(name, htmpc, htidkc, until=after_three)
    assert len(res.t) == 3 and len(calls) == 3


@dataclass(frozen=True)
class _Status:
    timings: Timings = field(default_factory=Timings)
    fallback: str | None = None


class _Spinner:
    """A scripted controller: turns the base at 2 rad/s, whatever the tasks."""

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot

    def check(self, config: SimConfig) -> None:
        pass

    def plant(self, x0: np.ndarray) -> VelocityPlant:
        return VelocityPlant(x0)

    def step(self, t: float, x: np.ndarray, tasks: object) -> LoopStep:
        v = np.zeros(NQ)
        v[2] = 2.0
        return LoopStep(_Status(), lambda _t: v)


def test_yaw_wrap_applies_to_any_controller(htmpc):
    res = closed_loop(_Spinner(htmpc.robot), [], home_state(htmpc), SimConfig(duration=5.0, yaw_wrap=np.pi))
    assert np.all(np.abs(res.x[:, 2]) <= np.pi + 0.2 + 1e-12)
    assert np.ptp(res.x[:, 2]) > np.pi


def test_htidkc_refuses_a_control_period_other_than_its_dt(htidkc):
    with pytest.raises(ConfigError, match="control_period 0.1 s differs"):
        closed_loop(HTIDKCLoop(htidkc), square_wave_tasks(htidkc), home_state(htidkc), SimConfig(duration=1.0))
