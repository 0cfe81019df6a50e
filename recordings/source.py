"""The one place replay, compare and plot read a recording (MCAP, see docs/REPLAY.md).

Recording contract: one MCAP channel per stack key, topic = the full Zenoh key, message encoding ``json``,
schema name = the message type name, schema encoding ``jsonschema``; message data = the payload bytes that
were on the bus; ``log_time`` = receive time [ns, wall clock]; ``publish_time`` = the message's ``stamp_ns``.
Channels whose topic starts with ``/foxglove/`` are Foxglove's well-known views of the data, not stack
keys: :func:`iter_recorded` and :func:`read_summary` leave them out unless asked.

Reading goes through :func:`iter_recorded` and :func:`read_summary` only, so the MCAP reader behind them
can be swapped for another (the recorder's own reader) in this module alone.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from mcap.exceptions import EndOfFile, McapError
from mcap.reader import McapReader, NonSeekingReader, make_reader
from mcap.records import Channel, Schema

from mm_description.errors import InputError

FOXGLOVE_PREFIX = "/foxglove/"
"""Topics of Foxglove's well-known channels (views of the data for the Foxglove app, not stack keys)."""

log = logging.getLogger(__name__)


class RecordingUnreadableError(InputError, ValueError):
    """A recording is missing, is not an MCAP file, is damaged, or lacks what was asked of it."""


@dataclass(frozen=True)
class RecordedChannel:
    """One channel of a recording: its topic (a full Zenoh key) and its schema."""

    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema: bytes


@dataclass(frozen=True)
class RecordedMessage:
    """One recorded message: topic, schema name, receive time, stamp and the payload bytes as on the bus."""

    topic: str
    schema_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass
class RecordingSummary:
    """The channels of a recording, each one's message count and the log-time span [ns]."""

    channels: dict[str, RecordedChannel] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None

    def check_topics(self, topics: Iterable[str]) -> None:
        """Raise :class:`RecordingUnreadableError` naming the topics the recording does not have."""
        unknown = sorted(set(topics) - set(self.channels))
        if unknown:
            raise RecordingUnreadableError(
                f"unknown topic{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}; "
                f"the recording has: {', '.join(sorted(self.channels)) or 'no channels'}")


def _open(path: str | Path) -> IO[bytes]:
    try:
        return open(path, "rb")  # noqa: SIM115  (closed by the callers' with-blocks)
    except FileNotFoundError:
        raise RecordingUnreadableError(f"{path}: no such recording") from None
    except OSError as exc:
        raise RecordingUnreadableError(f"{path}: cannot open the recording ({exc.strerror})") from None


def _channel(schema: Schema | None, channel: Channel) -> RecordedChannel:
    return RecordedChannel(channel.topic, channel.message_encoding, "" if schema is None else schema.name,
                           "" if schema is None else schema.encoding, b"" if schema is None else bytes(schema.data))


def _broken(path: str | Path, exc: Exception) -> RecordingUnreadableError:
    return RecordingUnreadableError(f"{path}: not a readable MCAP recording ({type(exc).__name__}: {exc})")


def _reader(stream: IO[bytes]) -> McapReader:
    """The indexed reader if the file has a readable summary, else a linear one (an unfinished or cut file)."""
    reader = make_reader(stream)
    try:
        reader.get_summary()
    except (McapError, EndOfFile, ValueError, KeyError):
        stream.seek(0)
        return NonSeekingReader(stream)
    return reader


def iter_recorded(path: str | Path, topics: Iterable[str] | None = None, start_ns: int | None = None,
                  end_ns: int | None = None, *, include_foxglove: bool = False) -> Iterator[RecordedMessage]:
    """The messages of the recording at ``path`` in log-time order.

    ``topics`` (full keys) restricts the channels; ``start_ns`` / ``end_ns`` [ns, log time, absolute] the span
    (start inclusive, end exclusive). A recording whose writer never finished (no summary, last chunk cut)
    yields what it holds, with a warning. Raises :class:`RecordingUnreadableError` for a missing or broken file.
    """
    wanted = None if topics is None else sorted(set(topics))
    with _open(path) as stream:
        try:
            reader = _reader(stream)
            # An indexed file is merged in log-time order; a linear one (cut) is read as written, which is the
            # order the recorder received the messages in (sorting would need the whole file first).
            linear = not isinstance(reader, NonSeekingReader)
            count = 0
            for schema, channel, message in reader.iter_messages(topics=wanted, starting_at=start_ns,
                                                                  ending_before=end_ns, log_time_order=linear):
                if channel.topic.startswith(FOXGLOVE_PREFIX) and not include_foxglove:
                    continue
                count += 1
                yield RecordedMessage(channel.topic, "" if schema is None else schema.name, message.log_time,
                                      message.publish_time, bytes(message.data))
        except EndOfFile:
            if count == 0:
                raise RecordingUnreadableError(f"{path}: not a readable MCAP recording (it ends early)") from None
            log.warning("%s ends early (its writer did not finish): read %d messages", path, count)
        except (McapError, ValueError, KeyError, OSError) as exc:  # a damaged record, a bad magic
            raise _broken(path, exc) from None


def read_summary(path: str | Path, *, include_foxglove: bool = False) -> RecordingSummary:
    """Channels, message counts and span of the recording at ``path`` (its summary section, else one pass).

    Raises :class:`RecordingUnreadableError` for a missing or broken file.
    """
    result = RecordingSummary()
    with _open(path) as stream:
        try:
            summary = make_reader(stream).get_summary()
        except (EndOfFile, McapError, ValueError, KeyError, OSError):  # no readable summary: a linear pass below
            summary = None
    if summary is not None and summary.statistics is not None and summary.chunk_indexes:
        for channel_id, channel in summary.channels.items():
            if channel.topic.startswith(FOXGLOVE_PREFIX) and not include_foxglove:
                continue
            result.channels[channel.topic] = _channel(summary.schemas.get(channel.schema_id), channel)
            result.counts[channel.topic] = summary.statistics.channel_message_counts.get(channel_id, 0)
        if summary.statistics.message_count:
            result.start_ns = summary.statistics.message_start_time
            result.end_ns = summary.statistics.message_end_time
        return result
    # No summary (an unfinished file): one linear pass.
    with _open(path) as stream:
        try:
            reader = _reader(stream)
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                if channel.topic.startswith(FOXGLOVE_PREFIX) and not include_foxglove:
                    continue
                result.channels.setdefault(channel.topic, _channel(schema, channel))
                result.counts[channel.topic] = result.counts.get(channel.topic, 0) + 1
                t = message.log_time
                result.start_ns = t if result.start_ns is None else min(result.start_ns, t)
                result.end_ns = t if result.end_ns is None else max(result.end_ns, t)
        except EndOfFile:
            if not result.channels:
                raise RecordingUnreadableError(f"{path}: not a readable MCAP recording (it ends early)") from None
        except (McapError, ValueError, KeyError, OSError) as exc:
            raise _broken(path, exc) from None
    return result
