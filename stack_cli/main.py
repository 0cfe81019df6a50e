"""``htmpc-stack``'s parser and entry point: every command of the package, registered in order."""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence

from htmpc_stack.supervisor import PROGRESS_LOGGER, StartupError, StartupInterrupted
from stack_cli import bench, certs, check, operator, profiles, recordings, run, say, settings
from stack_cli.command import Command
from stackbase.errors import ConfigError

COMMANDS: tuple[Command, ...] = (
    *run.COMMANDS,  # up, demo
    bench.BENCH,
    recordings.INFO,
    bench.BENCH_DRIVER,
    check.CHECK,
    operator.INJECT,
    operator.EVENT,
    operator.PLAN,
    certs.CERTS,
    say.SAY,
    Command.of("settings", settings),
    recordings.REPLAY,
    recordings.COMPARE,
    recordings.PLOT,
    Command.of("profiles", profiles),
)
"""The subcommands, in the order ``htmpc-stack --help`` lists them. A command in a module of its own (with
``add_arguments(parser)``, ``run(args)`` and ``HELP``) is one line: ``Command.of("name", module)``."""


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every command. Given the command line ``argv``, only the chosen command's arguments are
    defined (``say``'s come from the planner, slow to import), none without a command (``--help``): the
    others are listed with their help."""
    parser = argparse.ArgumentParser(prog="htmpc-stack", description="Run the HTMPC stack's processes from a profile.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)
    chosen = None if argv is None else next((word for word in argv if not word.startswith("-")), "")
    for command in COMMANDS:
        command.register(sub, arguments=chosen is None or chosen == command.name)
    return parser


def _show_progress() -> None:
    """Print the supervisor's start-up progress (groups, the controller's first build) on stderr."""
    progress = logging.getLogger(PROGRESS_LOGGER)
    if not progress.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(message)s"))
        progress.addHandler(handler)
    progress.setLevel(logging.INFO)
    progress.propagate = False


def main(argv: Sequence[str] | None = None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    args = build_parser(words).parse_args(words)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    _show_progress()
    try:
        return args.func(args)
    except StartupInterrupted as exc:
        print(f"htmpc-stack: {exc}", file=sys.stderr)
        return 128 + exc.signum
    except (ConfigError, StartupError) as exc:  # ConfigError: a profile (ProfileError), a setting, a session
        print(f"htmpc-stack: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (`htmpc-stack settings | head`): quiet, as a shell tool is
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error when Python flushes
        return 141  # 128 + SIGPIPE, what a shell reports for a tool that a pipe's reader stopped


if __name__ == "__main__":
    sys.exit(main())
