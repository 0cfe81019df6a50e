"""``check``: ask every configured device what it is, moving nothing."""

from __future__ import annotations

import argparse
from pathlib import Path

from htmpc_stack.profile import load_profile
from stack_cli.command import Command
from stack_cli.common import add_host_argument, profile_path
from stackbase.argtypes import SECONDS


def add_check_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--profile", type=profile_path, required=True, help="profile YAML, or a packaged profile's name")
    p.add_argument("--log-dir", default="results/check-logs", help="logs of what it starts (results/check-logs)")
    p.add_argument("--startup-timeout", type=SECONDS, default=120.0,
                   help="seconds each group before the devices may take to come alive (120)")
    add_host_argument(p)


def cmd_check(args: argparse.Namespace) -> int:
    from htmpc_stack.check import format_results, run_check  # noqa: PLC0415

    profile = load_profile(args.profile)
    print(f"checking the devices of {profile.path} (logs in {args.log_dir})...", flush=True)
    results = run_check(profile, Path(args.log_dir), startup_timeout_s=args.startup_timeout, host=args.host)
    for line in format_results(results):
        print(line)
    return 0 if all(r.ok for r in results) else 1


CHECK = Command("check", "connect to every configured device and print what it found, moving nothing (exit 1 if one "
                "is missing)", add_check_arguments, cmd_check)
