"""The ``replay``, ``compare`` and ``plot`` subcommands of ``htmpc-stack`` (arguments and entry points).

:func:`add_recording_commands` defines the arguments (imported by :mod:`htmpc_stack.cli` when it builds its
parser); the ``run_*`` functions do the work and return the exit status: 0 done, 1 a difference
(compare) or a stalled lockstep replay, 2 a bad file or argument.
"""

from __future__ import annotations

import argparse
import logging
import math
import signal
import sys
import time
from collections.abc import Callable
from typing import Any

from htmpc_stack.zconfig import DEFAULT_ROUTER_ENDPOINT, peer_config
from stackbase.errors import ConfigError

log = logging.getLogger("htmpc-stack")


def _speed(text: str) -> float | None:
    """``--speed``: a finite factor > 0, or ``max`` (no pacing)."""
    if text.strip().lower() == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number or 'max'") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text} is not a finite number > 0 (or 'max')")
    return value


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"{text} is not a finite number of seconds >= 0")
    return value


def _list(text: str) -> tuple[str, ...]:
    items = tuple(item.strip() for item in text.split(",") if item.strip())
    if not items:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a comma-separated list")
    return items


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text} is not a port 0-65535")
    return value


def add_recording_commands(sub: Any, *, replay: Callable[..., int], compare: Callable[..., int],
                           plot: Callable[..., int]) -> None:
    """Add ``replay``, ``compare`` and ``plot`` to the subparsers ``sub``."""
    text = "publish a recording's messages on the bus with their original timing (docs/REPLAY.md)"
    p = sub.add_parser("replay", help=text, description=text)
    p.add_argument("file", help="MCAP recording")
    p.add_argument("--speed", type=_speed, default=1.0, help="replay speed factor, or 'max' for no pacing (1)")
    p.add_argument("--start", type=_seconds, default=None, help="start this many seconds into the recording")
    p.add_argument("--end", type=_seconds, default=None, help="end this many seconds into the recording")
    p.add_argument("--topics", type=_list, default=None,
                   help="comma-separated keys to replay (full, or relative to the robot root); default all")
    p.add_argument("--loop", action="store_true", help="start over at the end, until Ctrl-C")
    p.add_argument("--only", type=_list, default=None,
                   help="source replacement: replay only the keys under these prefixes, relative to the robot "
                        "root (e.g. state/,mocap/); live nodes run on them")
    p.add_argument("--lockstep", action=argparse.BooleanOptionalAction, default=None,
                   help="wait for the live stack's plant step requests (default: with --only when the "
                        "recording has them)")
    p.add_argument("--lockstep-wait", type=_seconds, default=60.0,
                   help="seconds to wait for one step request of the live stack (60)")
    p.add_argument("--router", default=DEFAULT_ROUTER_ENDPOINT,
                   help=f"router to connect to ({DEFAULT_ROUTER_ENDPOINT})")
    p.add_argument("--robot", default=None, help="robot whose keys to replay (default: the recording's)")
    p.add_argument("--wait-subscribers", type=_seconds, default=5.0,
                   help="seconds to wait for a subscriber on each replayed key before starting (5)")
    p.add_argument("--live-view", action="store_true", help="also serve the replay to Foxglove (WebSocket)")
    p.add_argument("--live-view-port", type=_port, default=8765, help="live view port on 127.0.0.1 (8765)")
    p.set_defaults(func=replay)

    text = "compare two recordings key by key: messages matched by stamp, field differences against tolerances"
    p = sub.add_parser("compare", help=text, description=text)
    p.add_argument("a", help="MCAP recording (reference)")
    p.add_argument("b", help="MCAP recording (compared)")
    p.add_argument("--tol", action="append", default=[], metavar="FIELD=VALUE",
                   help="tolerance of a field (a pattern: qd, qd[2], tasks*, or KEY:FIELD); repeatable; "
                        "default 1e-9 for every numeric field")
    p.add_argument("--topics", type=_list, default=None,
                   help="comma-separated keys to compare (full, or relative to the robot root); default all")
    p.add_argument("--overlap", action="store_true",
                   help="per key, compare only the stamps both recordings cover (edges are not missing)")
    p.add_argument("--stamps", default=None, metavar="FROM:TO",
                   help="compare only messages stamped FROM..TO [ns], inclusive; either side may be empty")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    p.set_defaults(func=compare)

    text = "plot a recording: task errors, base path and targets, solve times, deadline misses (PNG)"
    p = sub.add_parser("plot", help=text, description=text)
    p.add_argument("file", help="MCAP recording")
    p.add_argument("--out", default="results/plots", help="folder for the PNG files (results/plots)")
    p.set_defaults(func=plot)


def run_replay_command(args: argparse.Namespace) -> int:
    from recordings.replay import ReplayOptions, StepGate, plan_replay  # noqa: PLC0415
    from recordings.source import RecordingUnreadableError  # noqa: PLC0415

    try:
        options = ReplayOptions(speed=args.speed, start_s=args.start, end_s=args.end, topics=args.topics,
                                only=args.only, robot=args.robot, lockstep=args.lockstep,
                                loops=None if args.loop else 1, lockstep_wait_s=args.lockstep_wait)
        plan = plan_replay(args.file, options)
        peer_config([args.router])  # the endpoint's policy checks, before anything opens
    except (RecordingUnreadableError, ValueError, ConfigError) as exc:
        print(f"htmpc-stack replay: error: {exc}", file=sys.stderr)
        return 2
    gate = StepGate() if plan.lockstep else None
    stopped = [False]
    previous: dict[int, Any] = {}
    try:
        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, lambda *_: stopped.__setitem__(0, True))
    except ValueError:  # not the main thread: no handlers
        pass
    try:
        return _replay(args, plan, options, gate, stopped)
    finally:
        for number, handler in previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)


def _replay(args: argparse.Namespace, plan: Any, options: Any, gate: Any, stopped: list[bool]) -> int:
    from recordings.replay import BusSink, ReplayStalledError, run_replay, time_progress  # noqa: PLC0415
    from recordings.source import RecordedMessage, RecordingUnreadableError  # noqa: PLC0415

    config = peer_config([args.router])
    live = None
    sink = BusSink(config, {t: plan.summary.channels[t].schema_name for t in plan.topics}, robot=plan.robot,
                   gate=gate)
    try:
        missing = sink.wait_for_subscribers(args.wait_subscribers)
        if missing:
            log.warning("no subscriber yet on %s; replaying anyway", ", ".join(missing))
        send: Callable[[RecordedMessage], None] = sink
        if args.live_view:
            from recordings.live_view import LiveView  # noqa: PLC0415

            live = LiveView(port=args.live_view_port)
            for channel in plan.summary.channels.values():
                live.add_channel(channel.topic, channel.schema_name, channel.schema_encoding, channel.schema)
            print(f"live view on ws://127.0.0.1:{live.port}", file=sys.stderr, flush=True)
            view = live

            def send(message: RecordedMessage) -> None:
                sink(message)
                view.log(message.topic, message.data, time.time_ns())

        mode = "lockstep (waits for the live stack's step requests)" if plan.lockstep else "timed"
        print(f"replaying {len(plan.topics)} keys of {plan.robot} from {args.file} ({mode})", file=sys.stderr,
              flush=True)
        result = run_replay(plan, options, send, gate=gate, stop=lambda: stopped[0], progress=time_progress())
    except ReplayStalledError as exc:
        print(f"htmpc-stack replay: {exc}", file=sys.stderr)
        return 1
    except RecordingUnreadableError as exc:
        print(f"htmpc-stack replay: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if live is not None:
            live.close()
        sink.close()
    print(f"replayed {result.published} messages ({result.loops} pass{'es' if result.loops != 1 else ''})",
          file=sys.stderr)
    return 0


def run_compare_command(args: argparse.Namespace) -> int:
    import json  # noqa: PLC0415

    from recordings.compare import (  # noqa: PLC0415
        compare_recordings,
        format_table,
        parse_stamp_range,
        parse_tolerances,
    )
    from recordings.source import RecordingUnreadableError  # noqa: PLC0415

    try:
        tolerances = parse_tolerances(args.tol)
        stamps = parse_stamp_range(args.stamps)
        report = compare_recordings(args.a, args.b, tolerances=tolerances, topics=args.topics, overlap=args.overlap,
                                    stamps=stamps)
    except (RecordingUnreadableError, ValueError) as exc:
        print(f"htmpc-stack compare: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(report.to_json(), indent=2))
    else:
        for line in format_table(report):
            print(line)
    return 0 if report.ok else 1


def run_plot_command(args: argparse.Namespace) -> int:
    from pathlib import Path  # noqa: PLC0415

    from recordings.plot import plot_recording  # noqa: PLC0415
    from recordings.source import RecordingUnreadableError  # noqa: PLC0415

    try:
        result = plot_recording(args.file, Path(args.out))
    except RecordingUnreadableError as exc:
        print(f"htmpc-stack plot: error: {exc}", file=sys.stderr)
        return 2
    for warning in result.warnings:
        print(f"htmpc-stack plot: warning: {warning}", file=sys.stderr)
    for path in result.written:
        print(path)
    return 0
