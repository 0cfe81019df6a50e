"""An empty fixed-rate loop: how many deadlines the machine itself misses, as a baseline for the stack's.

``python -m htmpc_stack.timer_baseline --rate 50 --duration 60`` sleeps to each tick of a
:class:`~htmpc_stack.runtime.TickSchedule` and does no work; a tick whose wake-up comes after the next tick
is due counts the ticks it skipped, exactly as the controller counts its deadline misses. On a machine
whose CPUs are sometimes not scheduled for tens of milliseconds (shared virtual machines), this floor is
far from zero; ``htmpc-stack bench`` runs it beside the stack and prints both.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from htmpc_stack.runtime import TickSchedule


def run(rate_hz: float, duration_s: float) -> dict[str, float | int]:
    """Run the empty loop for ``duration_s`` [s] at ``rate_hz`` [Hz]; its ticks, misses and wake-up lags [ms]."""
    schedule = TickSchedule(1.0 / rate_hz, time.monotonic())
    end_s = schedule.start_s + duration_s
    ticks = misses = 0
    lags_ms: list[float] = []
    while schedule.due_s < end_s:
        time.sleep(max(0.0, schedule.due_s - time.monotonic()))
        lags_ms.append(1e3 * (time.monotonic() - schedule.due_s))
        skipped = schedule.skip_to(time.monotonic())
        ticks += 1 + skipped
        misses += skipped
    lags_ms.sort()
    return {
        "ticks": ticks,
        "misses": misses,
        "miss_percent": 100.0 * misses / ticks if ticks else 0.0,
        "wake_lag_median_ms": lags_ms[len(lags_ms) // 2] if lags_ms else 0.0,
        "wake_lag_p99_ms": lags_ms[min(len(lags_ms) - 1, int(0.99 * len(lags_ms)))] if lags_ms else 0.0,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=50.0, help="tick rate [Hz] (50)")
    parser.add_argument("--duration", type=float, default=60.0, help="run time [s] (60)")
    args = parser.parse_args(argv)
    if not (args.rate > 0 and args.duration > 0):
        parser.error("--rate and --duration must be > 0")
    print(json.dumps(run(args.rate, args.duration)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
