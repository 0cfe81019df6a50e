"""Wall-clock cost of one physics step, with the robot moving in the delivery scene.

Run: ``python -m simplant.step_benchmark [--steps 5000]``.
"""

import argparse
import time
from dataclasses import dataclass

import numpy as np

from simplant.plant import Plant
from simplant.robot import VELOCITY_BOUNDS

_COMMAND_FRACTION_OF_BOUNDS = 0.25


@dataclass(frozen=True)
class StepTiming:
    """Per-step wall-clock statistics [µs] over ``steps`` calls of ``Plant.step()``."""

    steps: int
    median_us: float
    p99_us: float
    max_us: float


def measure_step_time(plant: Plant, steps: int) -> StepTiming:
    """Time ``steps`` single steps while the base and arm move at a quarter of their velocity bounds."""
    plant.apply_velocity_command(_COMMAND_FRACTION_OF_BOUNDS * np.array(VELOCITY_BOUNDS))
    durations_ns = np.empty(steps)
    for i in range(steps):
        start = time.perf_counter_ns()
        plant.step()
        durations_ns[i] = time.perf_counter_ns() - start
    micros = durations_ns / 1e3
    return StepTiming(
        steps=steps,
        median_us=float(np.median(micros)),
        p99_us=float(np.percentile(micros, 99)),
        max_us=float(micros.max()),
    )


def main() -> None:
    """Print the step-time statistics of a default plant."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="number of physics steps to time")
    args = parser.parse_args()
    timing = measure_step_time(Plant(), args.steps)
    print(
        f"{timing.steps} steps: median {timing.median_us:.1f} µs, p99 {timing.p99_us:.1f} µs, "
        f"max {timing.max_us:.1f} µs per step"
    )


if __name__ == "__main__":
    main()
