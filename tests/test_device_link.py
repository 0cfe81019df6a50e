"""The device-link helper (drivers/device_link.py) on a fake clock: start-up retry, reconnection, fault latch."""

from __future__ import annotations

import logging

import pytest

from drivers.device_link import Deadline, DeviceLink, FaultLatch, RetryTimer, until_reachable
from htmpc_stack.runtime.clock import FakeClock
from stackbase.errors import DeviceError

LOG = logging.getLogger("test.device_link")


class Sleeper:
    """Waits by moving a fake clock; ``stop_at`` [s]: asked to stop once the clock reaches it."""

    def __init__(self, clock: FakeClock, stop_at: float = float("inf")) -> None:
        self.clock = clock
        self.waits: list[float] = []
        self.stop_at = stop_at

    def __call__(self, seconds: float) -> bool:
        self.waits.append(seconds)
        self.clock.advance(seconds)
        return self.clock.monotonic_s() >= self.stop_at


class Device:
    """Answers from attempt ``answers_at`` on (1-based); earlier ones raise ``error``."""

    def __init__(self, answers_at: int, error: Exception | None = None) -> None:
        self.answers_at = answers_at
        self.error = error if error is not None else ConnectionRefusedError("refused")
        self.attempts = 0

    def __call__(self) -> str:
        self.attempts += 1
        if self.attempts < self.answers_at:
            raise self.error
        return f"link {self.attempts}"


def test_the_start_retries_every_period_until_the_device_answers(caplog: pytest.LogCaptureFixture) -> None:
    clock, device = FakeClock(100.0), Device(answers_at=4)
    wait = Sleeper(clock)
    deadline = Deadline.after(30.0, clock)
    with caplog.at_level(logging.WARNING):
        assert until_reachable(device, what="the box at 10.0.0.1:1", deadline=deadline, period_s=1.0, log=LOG,
                               clock=clock, wait=wait) == "link 4"
    assert wait.waits == [1.0, 1.0, 1.0]
    assert "start-up: the box at 10.0.0.1:1 not reachable (attempt 3): refused; trying again in 1.0 s" in caplog.text


def test_past_the_deadline_the_start_is_a_device_error_naming_the_timeout() -> None:
    clock, device = FakeClock(100.0), Device(answers_at=100)
    wait = Sleeper(clock)
    with pytest.raises(DeviceError, match=r"^the bus can0 cannot be opened within startup_timeout_s 2.5 s "
                                          r"\(4 attempts\): refused$"):
        until_reachable(device, what="the bus can0", deadline=Deadline.after(2.5, clock), period_s=1.0, log=LOG,
                        clock=clock, wait=wait, failed="cannot be opened")
    assert wait.waits == [1.0, 1.0, 0.5]  # the last wait ends at the deadline, not a period past it


def test_a_refusal_is_not_retried() -> None:
    clock, device = FakeClock(100.0), Device(answers_at=3, error=ValueError("recipe refused"))
    wait = Sleeper(clock)
    with pytest.raises(ValueError, match="recipe refused"):
        until_reachable(device, what="x", deadline=Deadline.after(30.0, clock), period_s=1.0, log=LOG, clock=clock,
                        wait=wait)
    assert device.attempts == 1 and wait.waits == []


def test_a_start_stopped_while_waiting_ends_at_once() -> None:
    clock, device = FakeClock(100.0), Device(answers_at=100)
    wait = Sleeper(clock, stop_at=101.0)
    with pytest.raises(DeviceError, match="stopped during the start-up"):
        until_reachable(device, what="x", deadline=Deadline.after(30.0, clock), period_s=1.0, log=LOG, clock=clock,
                        wait=wait)
    assert device.attempts == 1


def test_after_a_loss_the_link_reconnects_at_most_once_a_period(caplog: pytest.LogCaptureFixture) -> None:
    clock, device = FakeClock(100.0), Device(answers_at=1)
    link = DeviceLink("the box", device, period_s=0.5, log=LOG, clock=clock, wait=Sleeper(clock),
                      first_level=logging.WARNING)
    assert link.start(Deadline.after(1.0, clock)) == "link 1" and link.connections == 1
    link.lost(clock.monotonic_s())
    device.answers_at = 4  # attempts 2 and 3 fail
    now = clock.monotonic_s()
    assert link.wait_s(now) == 0.5 and link.reconnect(now) is None and device.attempts == 1
    tries = []
    with caplog.at_level(logging.DEBUG):
        for _ in range(20):  # 0.1 s steps
            clock.advance(0.1)
            tries.append(link.reconnect(clock.monotonic_s()))
    made = [t for t in tries if t is not None]
    assert made == ["link 4"] and device.attempts == 4 and link.connections == 2
    assert [r.levelno for r in caplog.records if "the box not reachable" in r.getMessage()] == [
        logging.WARNING, logging.DEBUG]  # the first failure after the loss at the given level, the rest at debug


def test_the_retry_timer_is_due_once_a_period_and_can_be_postponed() -> None:
    timer = RetryTimer(1.0)
    assert timer.due(0.0) and not timer.due(0.5) and timer.due(1.0)
    timer.postpone(1.0, 10.0)
    assert not timer.due(10.9) and timer.wait_s(10.5) == pytest.approx(0.5) and timer.due(11.0)


def test_the_fault_latch_keeps_the_first_cause_and_resumes_only_if_allowed() -> None:
    latch = FaultLatch(resume_after_fault=False)
    assert not latch.commanding and latch.may_start and latch.cause is None
    latch.trip("local mode")  # before commanding: a cause, no stop
    assert latch.cause == "local mode" and latch.may_start
    assert latch.resume() == "local mode" and latch.commanding and latch.cause is None
    assert latch.trip("protective stop") and not latch.commanding and not latch.may_start
    assert not latch.trip("program stopped")  # a consequence, not the cause
    assert latch.cause == "protective stop"
    again = FaultLatch(resume_after_fault=True)
    again.resume()
    assert again.trip("connection lost") and again.may_start
