"""What several commands share: the profile and host options, the stack options of ``up`` and ``demo``."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from htmpc_stack import profiles
from htmpc_stack.profile_recorder import DEFAULT_RECORD_DIR, RECORD_DIR_ENV
from htmpc_stack.profiles import find_profile, packaged_profile
from htmpc_stack.supervisor import Supervisor
from stackbase.argtypes import SECONDS
from stackbase.errors import ConfigError

REPO = Path(__file__).resolve().parent.parent
DEFAULT_PROFILE = packaged_profile(profiles.DEFAULT)
HOST_ENV = "HTMPC_HOST"
"""The machine a command runs on, for a profile of several hosts, when ``--host`` is not given."""


def add_host_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default=os.environ.get(HOST_ENV) or None,
                        help=f"with a profile of several hosts: the one this machine is (default ${HOST_ENV})")


def profile_path(text: str) -> str:
    """An argparse type: a profile file, or a packaged profile's name (:func:`~htmpc_stack.profiles.find_profile`)."""
    try:
        return str(find_profile(text))
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_running_profile(parser: argparse.ArgumentParser, listener: str) -> None:
    """``--profile`` (required), ``--timeout`` to wait for ``listener`` and ``--host``: the options of a command
    that talks to a running stack."""
    parser.add_argument("--profile", type=profile_path, required=True, help="the running stack's profile")
    parser.add_argument("--timeout", type=SECONDS, default=10.0, help=f"wait this long for the {listener} [s] (10)")
    add_host_argument(parser)


def add_stack_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of a command that starts the stack (``up``, ``demo``)."""
    parser.add_argument("--profile", type=profile_path, default=str(DEFAULT_PROFILE),
                        help=f"profile YAML, or a packaged profile's name ({profiles.DEFAULT})")
    parser.add_argument("--log-dir", default="results/stack-logs", help="per-process logs (results/stack-logs)")
    parser.add_argument("--startup-timeout", type=SECONDS, default=180.0,
                        help="seconds each group may take to come alive (180; the first run compiles)")
    parser.add_argument("--no-record", action="store_true",
                        help=f"run without the MCAP recorder (default: record into ${RECORD_DIR_ENV} or "
                             f"{DEFAULT_RECORD_DIR})")
    add_host_argument(parser)


def share(supervisor: Supervisor) -> str:
    """``the stack`` or ``host NAME's share of the stack``, for people."""
    return "the stack" if supervisor.host is None else f"host {supervisor.host}'s share of the stack"
