"""The random square-wave generator and the normalised base-error metric on hand-made inputs."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.metrics import (
    EE_HOME_XY,
    normalised_base_error,
    random_peaks,
    split_index,
    time_average,
)
from htmpc.errors import InputError


class ScriptedGenerator:
    """Stands in for numpy's Generator: ``random()`` returns the scripted values in order."""

    def __init__(self, values: list[float]) -> None:
        self.values = list(values)

    def random(self) -> float:
        return self.values.pop(0)


def test_generator_draws_radius_then_angle_and_rejects_far_peaks():
    # (0, 0): r 2.08, θ 0 -> (3.56985, 0.17431), |peak| > 3 m: rejected. (0.5, 0.5): r 2.205, θ π: accepted.
    peaks = random_peaks(ScriptedGenerator([0.0, 0.0, 0.5, 0.5]), 1)
    np.testing.assert_allclose(peaks, [[1.48985 - 2.205, 0.17431]], atol=1e-12)


def test_generator_is_seeded_and_every_peak_in_range():
    a = random_peaks(np.random.default_rng(3), 25)
    np.testing.assert_array_equal(a, random_peaks(np.random.default_rng(3), 25))
    radius = np.linalg.norm(a - EE_HOME_XY, axis=1)
    assert a.shape == (25, 2)
    assert np.all((radius >= 2.08) & (radius < 2.33)) and np.all(np.linalg.norm(a, axis=1) < 3.0)


def test_time_average_repeats_the_last_spacing():
    # dt = [1, 2, 2]: (1*1 + 2*2 + 3*2) / (3 - 0)
    assert time_average(np.array([0.0, 1.0, 3.0]), np.array([1.0, -2.0, 3.0])) == pytest.approx(11.0 / 3.0)


def test_split_and_normalised_parts():
    t = np.arange(6.0)
    ref = np.array([[1.0, 0.0]] * 3 + [[0.0005, 0.0]] + [[0.0, 0.0]] * 2)
    assert split_index(ref) == 3  # within 1e-3 of the final value from sample 3
    m = normalised_base_error(t, np.array([2.0, 1.0, 1.0, 4.0, 2.0, 0.0]), ref)
    assert m.split == 3
    assert m.part1 == pytest.approx((1.0 + 0.5 + 0.5) / 2.0)
    assert m.part2 == pytest.approx((1.0 + 0.5 + 0.0) / 2.0)


def test_metric_rejects_a_part_without_samples():
    with pytest.raises(InputError, match="at least two samples"):
        normalised_base_error(np.arange(3.0), np.ones(3), np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]))
