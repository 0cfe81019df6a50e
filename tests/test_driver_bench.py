"""``htmpc-stack bench-driver``: matching steps to their first moving sample on synthetic data, and a short run."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from htmpc_stack.bench import stats
from htmpc_stack.driver_bench import (
    FIGURES,
    KEEP,
    BenchedJointSample,
    Step,
    StepResponse,
    backend_figures,
    backend_profile,
    format_report,
    ratio,
    ratios,
    run_driver_bench,
    shows_motion,
    step_levels,
    step_responses,
)

REPO = Path(__file__).resolve().parents[1]
MS = 1_000_000  # [ns]


def samples_every_8_ms(start_ms: int, end_ms: int, qd_at, delay_ms: float = 1.0) -> list[BenchedJointSample]:
    """Samples stamped every 8 ms, received ``delay_ms`` later, with the stepped joint's qd from ``qd_at(t_ms)``."""
    return [BenchedJointSample(int((t + delay_ms) * MS), t * MS, qd_at(t)) for t in range(start_ms, end_ms, 8)]


def test_the_levels_step_from_rest_and_return_every_four() -> None:
    assert step_levels(6, 0.2) == [0.2, 0.0, -0.2, 0.0, 0.2, 0.0]
    assert sum(step_levels(8, 0.2)) == 0.0


def test_motion_is_a_share_of_the_step_in_its_direction() -> None:
    up, down, to_rest = Step(0, 0.0, 0.2), Step(0, 0.0, -0.2), Step(0, 0.2, 0.0)
    assert not shows_motion(0.02, up) and shows_motion(0.021, up)
    assert not shows_motion(-0.05, up)  # the wrong way
    assert shows_motion(-0.03, down) and not shows_motion(0.03, down)
    assert shows_motion(0.17, to_rest) and not shows_motion(0.19, to_rest) and not shows_motion(0.25, to_rest)
    assert shows_motion(0.05, up, fraction=0.2) and not shows_motion(0.03, up, fraction=0.2)
    with pytest.raises(ValueError, match="no step"):
        shows_motion(0.1, Step(0, 0.2, 0.2))


def test_each_step_is_matched_to_the_first_sample_received_after_it_that_moves() -> None:
    # steps at 100 ms (0 -> 0.2) and 300 ms (0.2 -> 0); the joint follows 20 ms after each, in 8 ms samples
    steps = [Step(300 * MS, 0.2, 0.0), Step(100 * MS, 0.0, 0.2)]  # any order

    def qd(t_ms: int) -> float:
        return 0.2 if 120 <= t_ms < 320 else 0.0

    samples = samples_every_8_ms(0, 500, qd, delay_ms=1.5)
    responses = step_responses(steps, reversed(samples))  # receipt order is restored
    assert [r.step.published_ns for r in responses] == [100 * MS, 300 * MS]
    first_up = next(s for s in samples if s.stamp_ns >= 120 * MS)
    first_down = next(s for s in samples if s.stamp_ns >= 320 * MS)
    assert [r.sample for r in responses] == [first_up, first_down]
    assert responses[0].measured_ms == pytest.approx(first_up.stamp_ns / MS - 100)
    assert responses[0].latency_ms == pytest.approx(responses[0].measured_ms + 1.5)  # plus the delivery


def test_a_sample_received_before_the_step_or_after_the_next_does_not_count() -> None:
    steps = [Step(100 * MS, 0.0, 0.2), Step(200 * MS, 0.2, 0.0)]
    # already moving before the first step's publication, then never again until well after the second step
    samples = [BenchedJointSample(90 * MS, 89 * MS, 0.2), BenchedJointSample(150 * MS, 149 * MS, 0.0),
               BenchedJointSample(250 * MS, 249 * MS, 0.2)]
    responses = step_responses(steps, samples)
    assert responses == [StepResponse(steps[0], None), StepResponse(steps[1], None)]
    assert responses[0].latency_ms is None and responses[0].measured_ms is None
    # the last step takes any later sample
    later = step_responses(steps[:1], samples)
    assert later[0].sample == samples[2]


def test_a_sample_received_at_the_publication_itself_is_not_a_response() -> None:
    step = Step(100 * MS, 0.0, 0.2)
    assert step_responses([step], [BenchedJointSample(100 * MS, 99 * MS, 0.2)]) == [StepResponse(step, None)]


def test_backend_figures_count_missed_steps_and_leave_them_out_of_the_latencies() -> None:
    steps = [Step(100 * MS, 0.0, 0.2), Step(200 * MS, 0.2, 0.0), Step(300 * MS, 0.0, -0.2)]
    # The third step is missed.
    samples = [BenchedJointSample(130 * MS, 128 * MS, 0.2), BenchedJointSample(240 * MS, 236 * MS, 0.0)]
    figures = backend_figures(steps, samples, state_ms=[1.0, 2.0, 3.0], plant_ms=[0.5])
    assert figures["steps"] == 3 and figures["missed_steps"] == 1
    assert figures["command_to_motion_ms"] == stats([30.0, 40.0])
    assert figures["command_to_motion_measured_ms"] == stats([28.0, 36.0])
    assert figures["reading_to_bus_ms"] == {"median": 2.0, "p99": pytest.approx(2.98), "n": 3}
    assert figures["baseline_plant_state_one_way_ms"] == {"median": 0.5, "p99": 0.5, "n": 1}
    empty = backend_figures([], [], [], [])
    assert empty["steps"] == 0 and empty["command_to_motion_ms"] == {"median": None, "p99": None, "n": 0}


def test_the_ratio_is_rtde_over_sim_and_none_without_figures() -> None:
    assert ratio(3.0, 2.0) == 1.5
    assert ratio(None, 2.0) is None and ratio(1.0, None) is None and ratio(1.0, 0.0) is None
    sim = {name: {"median": 2.0, "p99": 4.0, "n": 10} for name in FIGURES}
    rtde = {name: {"median": 3.0, "p99": 10.0, "n": 10} for name in FIGURES}
    rtde["reading_to_bus_ms"] = {"median": None, "p99": None, "n": 0}
    r = ratios(rtde, sim)
    assert r["command_to_motion_ms"] == {"median": 1.5, "p99": 2.5}
    assert r["reading_to_bus_ms"] == {"median": None, "p99": None}


def test_each_backend_runs_only_the_arms_processes_on_free_ports(tmp_path: Path) -> None:
    sim = backend_profile("sim", tmp_path / "sim.yaml")
    assert [n for g in sim.groups for n in g] == list(KEEP["sim"])  # the supervisor starts the groups only
    assert sim.processes["ur10"].settings["backend"] == "sim"
    rtde = backend_profile("rtde", tmp_path / "rtde.yaml")
    assert [n for g in rtde.groups for n in g] == list(KEEP["rtde"])
    emulator, driver = rtde.processes["ur_emulator"].settings, rtde.processes["ur10"].settings
    assert driver["backend"] == "rtde"
    ports = ("rtde_port", "secondary_port", "dashboard_port")
    assert [driver["rtde"][p] for p in ports] == [emulator[p] for p in ports]  # the driver dials the emulator
    assert not {emulator["rtde_port"], emulator["secondary_port"], emulator["dashboard_port"]} & {30004, 30002, 29999}
    assert rtde.router != "tcp/127.0.0.1:7447" and sim.router != "tcp/127.0.0.1:7447"


def test_too_many_steps_for_the_duration_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="at least"):
        run_driver_bench(1.0, 10, tmp_path, 10.0)


def test_the_report_puts_the_backends_side_by_side() -> None:
    figures = {name: {"median": 2.0, "p99": 4.0, "n": 10} for name in FIGURES}
    backend = {**figures, "steps": 10, "missed_steps": 0, "duration_s": 10.0, "hold_s": 1.0, "supervisor_reports": []}
    result = {"joint": 5, "speed_rad_s": 0.2, "motion_fraction": 0.1, "command_period_s": 0.02,
              "steps_per_backend": 10, "backends": {"sim": backend, "rtde": backend},
              "ratio_rtde_sim": ratios(figures, figures)}
    text = format_report(result)
    assert "sim median" in text and "rtde median" in text and "rtde/sim" in text
    assert "command -> motion (bus)" in text and "1.00" in text
    alone = format_report({**result, "backends": {"sim": backend}, "ratio_rtde_sim": None})
    assert "rtde" not in alone.splitlines()[1]


def test_the_command_line_takes_duration_steps_json_and_log_dir(capsys: pytest.CaptureFixture[str]) -> None:
    from stack_cli.main import build_parser, main

    args = build_parser().parse_args(["bench-driver", "--duration", "12", "--steps", "4", "--json",
                                      "--log-dir", "/tmp/x"])
    assert (args.duration, args.steps, args.json, args.log_dir) == (12.0, 4, True, "/tmp/x")
    defaults = build_parser().parse_args(["bench-driver"])
    assert (defaults.duration, defaults.steps, defaults.json) == (30.0, None, False)
    for bad in (["--steps", "0"], ["--steps", "1.5"], ["--duration", "-1"]):
        with pytest.raises(SystemExit) as exc:
            build_parser().parse_args(["bench-driver", *bad])
        assert exc.value.code == 2
    assert main(["bench-driver", "--duration", "1", "--steps", "10"]) == 1  # refused before anything starts
    assert "at least 0.3 s" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.realtime
def test_a_short_run_of_both_backends_reports_positive_finite_figures(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "stack_cli", "bench-driver", "--duration", "6", "--steps", "6", "--json",
         "--log-dir", str(tmp_path / "logs")],
        cwd=REPO, capture_output=True, text=True, timeout=300, check=True,
    )
    result = json.loads(out.stdout)
    assert set(result["backends"]) == {"sim", "rtde"}
    for name, backend in result["backends"].items():
        assert backend["steps"] == 6, name
        assert backend["command_to_motion_ms"]["n"] >= 3, (name, backend)  # a noisy machine may miss a step
        assert backend["reading_to_bus_ms"]["n"] > 100 and backend["baseline_plant_state_one_way_ms"]["n"] > 100
        for figure in ("command_to_motion_ms", "command_to_motion_measured_ms", "reading_to_bus_ms",
                       "baseline_plant_state_one_way_ms"):
            values = backend[figure]
            assert all(math.isfinite(values[k]) and values[k] > 0 for k in ("median", "p99")), (name, figure, values)
    for figure, r in result["ratio_rtde_sim"].items():
        assert all(math.isfinite(r[k]) and r[k] > 0 for k in ("median", "p99")), (figure, r)
    assert "rtde: the joint moves; measuring 6 steps" in out.stderr
    ridgeback = result["ridgeback"]  # then the Ridgeback's bus, against both firmwares
    assert set(ridgeback["firmwares"]) == {"streamed", "polled"} and ridgeback["clearpath"]["frames_per_s"] == 300
    assert ridgeback["firmwares"]["streamed"]["within_target"], ridgeback
