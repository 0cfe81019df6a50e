"""``htmpc-stack bench``: the latency/overhead join on synthetic samples, and a short real run."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from htmpc_stack.bench import PlanTiming, miss_figures, misses_within_margin, node_overheads, plan_timings, stats

REPO = Path(__file__).resolve().parents[1]
MS = 1_000_000  # [ns]


def test_latency_and_overhead_join_commands_and_statuses_by_source_stamp() -> None:
    s1, s2, s3 = 1_000 * MS, 1_020 * MS, 1_040 * MS
    commands = [
        (s1 + 3 * MS, s1), (s1 + 2 * MS, s1),  # out of order: the earliest is the plan's first command
        (s1 + 12 * MS, s1),  # interpolated later by the loop
        (s2 + 5 * MS, s2),
        (s3 + 1 * MS, 0),  # a zero command: no provenance
        (s3 + 9 * MS, s3 - 7),  # a stopping plan's source: no solve reported for it
    ]
    statuses = [(s1, 1.5), (s2, 4.0), (0, 0.0), (s3, 2.0)]  # s3: solved, but no command seen yet
    timings = plan_timings(commands, statuses)
    assert timings == [PlanTiming(s1, s1 + 2 * MS, 1.5), PlanTiming(s2, s2 + 5 * MS, 4.0)]
    assert [t.latency_ms for t in timings] == [2.0, 5.0]
    assert [t.overhead_ms for t in timings] == [0.5, 1.0]
    assert stats([t.overhead_ms for t in timings]) == {"median": 0.75, "p99": pytest.approx(0.995), "n": 2}
    assert stats([]) == {"median": None, "p99": None, "n": 0}
    assert stats(range(1, 102)) == {"median": 51.0, "p99": 100.0, "n": 101}


def test_node_overhead_cancels_the_transport_seen_by_the_bench() -> None:
    timings = [PlanTiming(1_000_000, 9_000_000, 5.0), PlanTiming(2_000_000, 12_000_000, 6.0),
               PlanTiming(3_000_000, 20_000_000, 4.0)]
    state_received = {1_000_000: 1_500_000, 2_000_000: 2_400_000}  # plan 3's source was not an arm sample
    command_received = {1_000_000: 7_000_000, 2_000_000: 9_200_000, 3_000_000: 20_500_000}
    assert node_overheads(timings, state_received, command_received) == pytest.approx([0.5, 0.8])


def test_the_overhead_parts_add_up_to_the_overhead() -> None:
    plan = PlanTiming(1_000 * MS, 1_006 * MS, 2.5, trigger_received_ns=1_001 * MS + 200_000,
                      step_start_ns=1_001 * MS + 500_000)
    to_controller, hand_off, in_step = plan.parts_ms()  # type: ignore[misc]
    assert (to_controller, hand_off) == pytest.approx((1.2, 0.3))
    assert to_controller + hand_off + in_step == pytest.approx(plan.overhead_ms)
    assert PlanTiming(1, 2, 0.5).parts_ms() is None  # a step that waited for no sample (or lockstep)


def test_the_miss_target_is_the_empty_loops_share_plus_half_a_point() -> None:
    assert misses_within_margin(2.7, 2.3) and misses_within_margin(0.0, 0.0)
    assert not misses_within_margin(2.9, 2.3)
    assert not misses_within_margin(None, 1.0) and not misses_within_margin(1.0, None)


def test_deadline_misses_over_the_window_count_lost_statuses_as_ticks() -> None:
    # (seq, cumulative deadline_misses); seq 12 lost on the way
    assert miss_figures([(10, 3), (11, 3), (13, 4), (14, 5)]) == {"misses": 2, "ticks": 4, "miss_percent": 50.0}
    assert miss_figures([(10, 3)]) == {"misses": 0, "ticks": 0, "miss_percent": None}


@pytest.mark.slow
def test_a_short_bench_run_reports_finite_figures(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "stack_cli", "bench", "--duration", "10", "--json",
         "--log-dir", str(tmp_path / "logs")],
        cwd=REPO, capture_output=True, text=True, timeout=240, check=True,
    )
    result = json.loads(out.stdout)
    assert result["plans"] > 100  # 50 Hz for 10 s
    for name in ("latency_ms", "solve_ms", "overhead_ms"):
        assert result[name]["n"] == result["plans"]
    for figures in (result["latency_ms"], result["solve_ms"], *result["baseline"].values()):
        assert all(math.isfinite(figures[k]) and figures[k] > 0 for k in ("median", "p99")), figures
    assert all(math.isfinite(result["overhead_ms"][k]) for k in ("median", "p99"))
    assert result["deadline"]["ticks"] > 100 and 0 <= result["deadline"]["miss_percent"] <= 100
    assert set(result["targets"]) == {"overhead_median_ms", "node_overhead_median_ms", "controller_own_median_ms",
                                      "miss_percent"}
    assert 0 < result["node_overhead_ms"]["n"] <= result["plans"]
    assert all(math.isfinite(result["node_overhead_ms"][k]) for k in ("median", "p99"))
    assert all(isinstance(t["met"], bool) for t in result["targets"].values())
    parts = result["overhead_parts_ms"]  # from the controller's stamps: the steps that waited for a sample
    assert 0 < parts["in_step"]["n"] == parts["hand_off"]["n"] <= result["plans"]
    assert parts["hand_off"]["median"] >= 0 and result["controller_own_ms"]["n"] == parts["in_step"]["n"]
    assert "measuring for 10 s" in out.stderr
    empty = result["deadline_baseline"]  # the empty loop beside the stack, same rate and time
    assert 450 <= empty["ticks"] <= 510 and 0 <= empty["misses"] <= empty["ticks"]


def test_the_empty_loop_baseline_counts_its_ticks_and_misses() -> None:
    from htmpc_stack.timer_baseline import run

    figures = run(rate_hz=100.0, duration_s=0.5)
    assert 48 <= figures["ticks"] <= 51 and 0 <= figures["misses"] < figures["ticks"]
    assert figures["miss_percent"] == pytest.approx(100.0 * figures["misses"] / figures["ticks"])
    assert 0.0 <= figures["wake_lag_median_ms"] <= figures["wake_lag_p99_ms"]
