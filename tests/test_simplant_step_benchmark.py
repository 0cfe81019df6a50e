"""One physics step stays well under the 0.2 ms budget (loose bound: shared CI machines vary)."""

from simplant import Plant
from simplant.step_benchmark import measure_step_time

STEP_BUDGET_US = 200.0


def test_step_is_fast() -> None:
    timing = measure_step_time(Plant(), steps=2000)
    assert timing.median_us < STEP_BUDGET_US
