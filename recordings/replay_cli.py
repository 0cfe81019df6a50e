"""The work of the ``replay``, ``compare`` and ``plot`` subcommands of ``htmpc-stack``.

Their arguments are defined by :mod:`stack_cli.recordings`; the ``run_*`` functions do the work and return the
exit status: 0 done, 1 a difference (compare) or a stalled lockstep replay, 2 a bad file or argument.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Callable
from typing import Any

from htmpc_stack.zconfig import peer_config
from stackbase.errors import ConfigError

log = logging.getLogger("htmpc-stack")


def prepare_replay(args: argparse.Namespace) -> tuple[Any, Any] | int:
    """``replay``'s plan and options from its arguments, checked before anything opens; or exit status 2."""
    from recordings.replay import ReplayOptions, plan_replay  # noqa: PLC0415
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
    return plan, options


def run_replay_command(args: argparse.Namespace, plan: Any, options: Any, stop: Callable[[], bool]) -> int:
    """Replay the prepared ``plan`` (:func:`prepare_replay`) until it ends or ``stop()``."""
    from recordings.replay import StepGate  # noqa: PLC0415

    return _replay(args, plan, options, StepGate() if plan.lockstep else None, stop)


def _replay(args: argparse.Namespace, plan: Any, options: Any, gate: Any, stop: Callable[[], bool]) -> int:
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
        result = run_replay(plan, options, send, gate=gate, stop=stop, progress=time_progress())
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
