"""``bench`` (the stack's latency, overhead and deadline misses) and ``bench-driver`` (the drivers' backends)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from htmpc_stack.profile import load_profile
from htmpc_stack.supervisor import StartupInterrupted
from stack_cli.command import Command
from stack_cli.common import add_host_argument, profile_path
from stack_cli.stop import StopFlag
from stackbase.argtypes import COUNT, SECONDS, numbers


def add_bench_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--duration", type=SECONDS, default=120.0, help="measurement time once the controller solves [s]")
    p.add_argument("--control-rate", type=numbers(0.0, strict=True, unit="[Hz]"), default=(50.0,),
                   metavar="HZ[,HZ...]", help="HTMPC control_rate_hz [Hz], or several, one run each (50; e.g. 50,100)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--record", action="store_true",
                   help="run the bench twice, without and then with the MCAP recorder, and report both "
                        "(deadline misses with and without recording)")
    p.add_argument("--log-dir", default="results/bench-logs", help="per-process logs (results/bench-logs)")
    p.add_argument("--startup-timeout", type=SECONDS, default=180.0,
                   help="seconds each group may take to come alive (180; the first run compiles)")
    p.add_argument("--hosts", action="store_true",
                   help="one host and two hosts (network namespaces: needs root), open and with TLS and access "
                        "control, one run each (docs/DEPLOYMENT.md); --duration is per run")
    p.add_argument("--profile", type=profile_path, default=None,
                   help="measure on this profile (its controller and planner get the bench's settings) instead of "
                        "sim; with several hosts, --host is the one that runs the controller")
    add_host_argument(p)


def cmd_bench(args: argparse.Namespace) -> int:
    from htmpc_stack.bench import format_report, run_bench  # noqa: PLC0415  (keep --help fast)

    stop = StopFlag().install()
    if args.hosts:
        return _bench_hosts(args, stop)
    profile = None
    if args.profile is not None:
        profile = load_profile(args.profile)
        profile.check_host(args.host)
    # One run per rate and, with --record, each without and then with the recorder, one after the other.
    runs = [(rate, record) for rate in args.control_rate for record in ((False, True) if args.record else (False,))]
    results: dict[str, Any] = {}
    try:
        for rate, record in runs:
            name = f"{rate:g} Hz" + (", with recorder" if record else ", without recorder" if args.record else "")
            log_dir = Path(args.log_dir)
            if len(runs) > 1:
                log_dir = log_dir / name.replace(" ", "-").replace(",", "")
            results[name] = run_bench(args.duration, rate, log_dir, args.startup_timeout, stop, record=record,
                                      profile=profile, host=args.host)
            if stop.is_set():
                break
    except StartupInterrupted:
        raise  # main() reports it with the signal's exit status
    except RuntimeError as exc:
        print(f"htmpc-stack bench: {exc}", file=sys.stderr)
        return 1
    if len(runs) == 1:
        (result,) = results.values()
        print(json.dumps(result, indent=2) if args.json else format_report(result))
        return 0  # a measurement: missing a target is reported, not an error
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    for name, result in results.items():
        print(f"=== {name} ===")
        print(format_report(result))
        for path in result.get("recordings", ()):
            print(f"  recording: {path}")
    return 0


def _bench_hosts(args: argparse.Namespace, stop: StopFlag) -> int:
    from htmpc_stack.hosts_bench import format_hosts_report, run_hosts_bench  # noqa: PLC0415

    if args.profile is not None or args.record or len(args.control_rate) > 1:
        print("htmpc-stack bench --hosts: runs its own profiles at one control rate, without the recorder "
              "(no --profile, --record or several rates)", file=sys.stderr)
        return 2
    try:
        results = run_hosts_bench(args.duration, args.control_rate[0], Path(args.log_dir), args.startup_timeout,
                                  stop)
    except StartupInterrupted:
        raise
    except RuntimeError as exc:
        print(f"htmpc-stack bench --hosts: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(results, indent=2) if args.json else format_hosts_report(results))
    return 0


def add_bench_driver_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--duration", type=SECONDS, default=30.0, help="measurement time per backend [s] (30)")
    p.add_argument("--steps", type=COUNT, default=None,
                   help="speed steps per backend, spread over --duration (default: one per second)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--log-dir", default="results/bench-driver-logs",
                   help="per-process logs, one folder per backend (results/bench-driver-logs)")
    p.add_argument("--startup-timeout", type=SECONDS, default=60.0,
                   help="seconds each group may take to come alive (60)")


def cmd_bench_driver(args: argparse.Namespace) -> int:
    from htmpc_stack.driver_bench import format_report, run_driver_bench  # noqa: PLC0415

    stop = StopFlag().install()
    try:
        result = run_driver_bench(args.duration, args.steps, Path(args.log_dir), args.startup_timeout, stop)
    except StartupInterrupted:
        raise  # main() reports it with the signal's exit status
    except (RuntimeError, ValueError) as exc:
        print(f"htmpc-stack bench-driver: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(result, indent=2) if args.json else format_report(result))
    return 0


BENCH = Command("bench", "measure state-to-command latency, overhead beyond the solve and deadline misses (sim stack)",
                add_bench_arguments, cmd_bench)
BENCH_DRIVER = Command(
    "bench-driver", "measure the UR10 driver's rtde backend (through the UR emulator) beside its sim backend: "
    "command -> joint motion and reading -> bus latency; then the Ridgeback's CAN frames/s and bus load against a "
    "streaming and a polling firmware, beside Clearpath's own driver's", add_bench_driver_arguments, cmd_bench_driver)
