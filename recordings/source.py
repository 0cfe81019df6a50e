"""The one place replay, compare and plot read a recording (MCAP, see docs/REPLAY.md).

Recording contract: one MCAP channel per stack key, topic = the full Zenoh key, message encoding ``json``,
schema name = the message type name, schema encoding ``jsonschema``; message data = the payload bytes that
were on the bus; ``log_time`` = receive time [ns, wall clock]; ``publish_time`` = the message's ``stamp_ns``.
Channels whose topic starts with ``/foxglove/`` are Foxglove's well-known views of the data, not stack
keys: :func:`iter_recorded` and :func:`read_summary` leave them out unless asked.

Reading goes through :func:`iter_recorded` and :func:`read_summary` only: this module adapts the recorder's
reader (:mod:`recordings.reader`: finished files through their index, unfinished or cut ones by streaming,
damage located by offset) to what replay, compare and plot need.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.reader import make_reader

from recordings.errors import RecordingError
from recordings.reader import ChannelInfo, RecordedMessage, iter_messages, read_recording

FOXGLOVE_PREFIX = "/foxglove/"
"""Topics of Foxglove's well-known channels (views of the data for the Foxglove app, not stack keys)."""

__all__ = ["FOXGLOVE_PREFIX", "ChannelInfo", "RecordedMessage", "RecordingSummary", "RecordingUnreadableError",
           "iter_recorded", "read_summary"]


class RecordingUnreadableError(RecordingError, ValueError):
    """A recording is missing, is not an MCAP file, is damaged, or lacks what was asked of it."""


@dataclass
class RecordingSummary:
    """The channels of a recording, each one's message count and the log-time span [ns]."""

    channels: dict[str, ChannelInfo] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    truncated: str | None = None
    """None for a finished file, else why it ends early (from the reader)."""

    def check_topics(self, topics: Iterable[str]) -> None:
        """Raise :class:`RecordingUnreadableError` naming the topics the recording does not have."""
        unknown = sorted(set(topics) - set(self.channels))
        if unknown:
            raise RecordingUnreadableError(
                f"unknown topic{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}; "
                f"the recording has: {', '.join(sorted(self.channels)) or 'no channels'}")


def _check_file(path: str | Path) -> None:
    if not Path(path).is_file():
        raise RecordingUnreadableError(f"{path}: no such recording", path=str(path))


def iter_recorded(path: str | Path, topics: Iterable[str] | None = None, start_ns: int | None = None,
                  end_ns: int | None = None, *, include_foxglove: bool = False) -> Iterator[RecordedMessage]:
    """The messages of the recording at ``path`` in the order recorded (the recorder's receive order).

    ``topics`` (full keys) restricts the channels; ``start_ns`` / ``end_ns`` [ns, log time, absolute] the span
    (start inclusive, end exclusive). A recording whose writer never finished yields what it holds. Raises
    :class:`RecordingUnreadableError` for a missing, non-MCAP or damaged file (after the messages before the
    damage).
    """
    _check_file(path)
    try:
        for message in iter_messages(path, None if topics is None else set(topics), start_ns, end_ns):
            if message.topic.startswith(FOXGLOVE_PREFIX) and not include_foxglove:
                continue
            yield message
    except RecordingError as exc:
        raise RecordingUnreadableError(f"not a readable recording: {exc}", path=str(path)) from None


def read_summary(path: str | Path, *, include_foxglove: bool = False) -> RecordingSummary:
    """Channels, message counts and span of the recording at ``path`` (a finished file's summary section, else
    one pass). Raises :class:`RecordingUnreadableError` for a missing, non-MCAP or damaged file."""
    _check_file(path)
    try:
        channels_only = read_recording(path, topics=())
    except RecordingError as exc:
        raise RecordingUnreadableError(f"not a readable recording: {exc}", path=str(path)) from None
    if channels_only.truncated is not None and not channels_only.channels:
        raise RecordingUnreadableError(f"{path}: not a readable recording: no channel before its end "
                                       f"({channels_only.truncated})", path=str(path))
    result = RecordingSummary(truncated=channels_only.truncated)
    for topic, channel in channels_only.channels.items():
        if include_foxglove or not topic.startswith(FOXGLOVE_PREFIX):
            result.channels[topic] = channel
    if channels_only.truncated is None:  # finished: the statistics of its summary
        try:
            with open(path, "rb") as stream:
                summary = make_reader(stream).get_summary()
        except Exception:  # noqa: BLE001  (the reader read it; count by a pass instead)
            summary = None
        if summary is not None and summary.statistics is not None:
            stats = summary.statistics
            for channel_id, record in summary.channels.items():
                if record.topic in result.channels:
                    result.counts[record.topic] = stats.channel_message_counts.get(channel_id, 0)
            if stats.message_count:
                result.start_ns, result.end_ns = stats.message_start_time, stats.message_end_time
            return result
    for message in iter_recorded(path, include_foxglove=include_foxglove):
        result.counts[message.topic] = result.counts.get(message.topic, 0) + 1
        t = message.log_time_ns
        result.start_ns = t if result.start_ns is None else min(result.start_ns, t)
        result.end_ns = t if result.end_ns is None else max(result.end_ns, t)
    return result
