"""RealTimePacer against a scripted clock."""

import logging

import pytest

from simplant import PlantError, RealTimePacer


class FakeClock:
    """A clock that advances only when slept on or when work is simulated."""

    def __init__(self) -> None:
        self.now = 100.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, duration: float) -> None:
        self.sleeps.append(duration)
        self.now += duration


def test_sleeps_the_rest_of_each_period() -> None:
    clock = FakeClock()
    pacer = RealTimePacer(100.0, clock=clock, sleep=clock.sleep)
    for _ in range(3):
        clock.now += 0.004  # 4 ms of work in a 10 ms period
        assert pacer.wait()
    assert clock.sleeps == pytest.approx([0.006] * 3)
    assert clock.now == pytest.approx(100.03)
    assert (pacer.ticks, pacer.overruns) == (3, 0)


def test_overrun_is_reported_and_not_caught_up(caplog: pytest.LogCaptureFixture) -> None:
    clock = FakeClock()
    pacer = RealTimePacer(100.0, clock=clock, sleep=clock.sleep)
    with caplog.at_level(logging.WARNING, logger="simplant.pacer"):
        clock.now += 0.025  # overruns by 15 ms
        assert not pacer.wait()
    assert pacer.overruns == 1 and pacer.worst_lateness_s == pytest.approx(0.015)
    assert "overrun" in caplog.text
    clock.now += 0.004
    assert pacer.wait()
    assert clock.sleeps == pytest.approx([0.006])  # a full period after the overrun, no burst


def test_rate_must_be_positive() -> None:
    with pytest.raises(PlantError):
        RealTimePacer(0.0)
