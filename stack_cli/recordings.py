"""The recordings' commands: ``info`` (describe an MCAP file), ``replay``, ``compare`` and ``plot``.

The arguments and the work of ``replay``, ``compare`` and ``plot`` are :mod:`recordings.replay_cli`'s.
"""

from __future__ import annotations

import argparse
import sys

from htmpc_stack.zconfig import DEFAULT_ROUTER_ENDPOINT
from stack_cli.command import Command
from stack_cli.stop import StopFlag
from stackbase.argtypes import PORT, names, number

SPEED = number(0.0, strict=True, words={"max": None})
"""``--speed``: a finite factor > 0, or ``max`` (no pacing: None)."""
OFFSET = number(0.0, kind="a finite number of seconds")
"""A time into the recording, or a wait, >= 0 [s]."""


def add_info_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="an .mcap file")


def cmd_info(args: argparse.Namespace) -> int:
    from recordings.errors import RecordingError  # noqa: PLC0415  (keep --help fast)
    from recordings.reader import describe, read_recording  # noqa: PLC0415

    try:
        recording = read_recording(args.file)
    except RecordingError as exc:
        print(f"htmpc-stack info: {exc}", file=sys.stderr)
        partial = exc.partial
        if partial is not None:
            for line in describe(partial):  # type: ignore[arg-type]
                print(line)
        return 1
    for line in describe(recording):
        print(line)
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from recordings.replay_cli import prepare_replay, run_replay_command  # noqa: PLC0415

    prepared = prepare_replay(args)
    if isinstance(prepared, int):
        return prepared
    with StopFlag() as stop:  # SIGINT, SIGTERM: the replay ends (the handlers before are back afterwards)
        return run_replay_command(args, *prepared, stop.is_set)


def cmd_compare(args: argparse.Namespace) -> int:
    from recordings.replay_cli import run_compare_command  # noqa: PLC0415

    return run_compare_command(args)


def cmd_plot(args: argparse.Namespace) -> int:
    from recordings.replay_cli import run_plot_command  # noqa: PLC0415

    return run_plot_command(args)


INFO = Command("info", "describe an MCAP recording: channels, counts, time range, metadata, whether it is truncated",
               add_info_arguments, cmd_info)


def add_replay_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="MCAP recording")
    p.add_argument("--speed", type=SPEED, default=1.0, help="replay speed factor, or 'max' for no pacing (1)")
    p.add_argument("--start", type=OFFSET, default=None, help="start this many seconds into the recording")
    p.add_argument("--end", type=OFFSET, default=None, help="end this many seconds into the recording")
    p.add_argument("--topics", type=names, default=None,
                   help="comma-separated keys to replay (full, or relative to the robot root); default all")
    p.add_argument("--loop", action="store_true", help="start over at the end, until Ctrl-C")
    p.add_argument("--only", type=names, default=None,
                   help="source replacement: replay only the keys under these prefixes, relative to the robot "
                        "root (e.g. state/,mocap/); live nodes run on them")
    p.add_argument("--lockstep", action=argparse.BooleanOptionalAction, default=None,
                   help="wait for the live stack's plant step requests (default: with --only when the "
                        "recording has them)")
    p.add_argument("--lockstep-wait", type=OFFSET, default=60.0,
                   help="seconds to wait for one step request of the live stack (60)")
    p.add_argument("--router", default=DEFAULT_ROUTER_ENDPOINT,
                   help=f"router to connect to ({DEFAULT_ROUTER_ENDPOINT})")
    p.add_argument("--robot", default=None, help="robot whose keys to replay (default: the recording's)")
    p.add_argument("--wait-subscribers", type=OFFSET, default=5.0,
                   help="seconds to wait for a subscriber on each replayed key before starting (5)")
    p.add_argument("--live-view", action="store_true", help="also serve the replay to Foxglove (WebSocket)")
    p.add_argument("--live-view-port", type=PORT, default=8765, help="live view port on 127.0.0.1 (8765)")


def add_compare_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("a", help="MCAP recording (reference)")
    p.add_argument("b", help="MCAP recording (compared)")
    p.add_argument("--tol", action="append", default=[], metavar="FIELD=VALUE",
                   help="tolerance of a field (a pattern: qd, qd[2], tasks*, or KEY:FIELD); repeatable; "
                        "default 1e-9 for every numeric field")
    p.add_argument("--topics", type=names, default=None,
                   help="comma-separated keys to compare (full, or relative to the robot root); default all")
    p.add_argument("--overlap", action="store_true",
                   help="per key, compare only the stamps both recordings cover (edges are not missing)")
    p.add_argument("--stamps", default=None, metavar="FROM:TO",
                   help="compare only messages stamped FROM..TO [ns], inclusive; either side may be empty")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")


def add_plot_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="MCAP recording")
    p.add_argument("--out", default="results/plots", help="folder for the PNG files (results/plots)")


REPLAY = Command("replay", "publish a recording's messages on the bus with their original timing (docs/REPLAY.md)",
                 add_replay_arguments, cmd_replay)
COMPARE = Command("compare", "compare two recordings key by key: messages matched by stamp, field differences "
                  "against tolerances", add_compare_arguments, cmd_compare)
PLOT = Command("plot", "plot a recording: task errors, base path and targets, solve times, deadline misses (PNG)",
               add_plot_arguments, cmd_plot)
COMMANDS = (INFO, REPLAY, COMPARE, PLOT)
