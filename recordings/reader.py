"""Read recordings: finished files through their summary and index, unfinished ones by streaming.

- :func:`read_recording` ``(path, topics=None, start_ns=None, end_ns=None) -> Recording``: channels, metadata,
  the messages (filtered), and :attr:`Recording.truncated`: None for a finished file, else why it ends early
  (a recorder that was killed: no summary, its last chunk cut or missing). A *corrupted* file (a chunk whose CRC
  does not match, garbage where a record should be) raises :class:`~recordings.errors.RecordingError` naming the
  file and the byte offset of the damaged record; ``error.partial`` is the :class:`Recording` of every message
  before it (``truncated`` says where it stopped).
- :func:`iter_messages` yields the same messages one by one (and raises the same error at the damage, after
  yielding what came before); a truncated file simply ends.
- :func:`open_recording` ``(path) -> Recording`` reads the whole file.

A finished file is read with mcap's seeking reader (summary, chunk index, time and topic filters); on any
error it is read again by streaming, which locates the damage.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import EndOfFile, McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from recordings.errors import RecordingError

MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class RecordedMessage:
    """One message of a recording; ``data`` the payload bytes as received."""

    topic: str
    schema_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int


@dataclass(frozen=True)
class ChannelInfo:
    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema: bytes


@dataclass
class Recording:
    """What could be read of one file."""

    path: Path
    channels: dict[str, ChannelInfo] = field(default_factory=dict)
    """By topic."""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    messages: list[RecordedMessage] = field(default_factory=list)
    truncated: str | None = None
    """None if the file is finished (it has its summary); else why it ends early."""

    def counts(self) -> dict[str, int]:
        """Messages per topic (of the messages read)."""
        counts: dict[str, int] = {}
        for message in self.messages:
            counts[message.topic] = counts.get(message.topic, 0) + 1
        return counts

    def time_range_ns(self) -> tuple[int, int] | None:
        """Earliest and latest log time [ns] of the messages read; None without messages."""
        if not self.messages:
            return None
        times = [m.log_time_ns for m in self.messages]
        return min(times), max(times)


def open_recording(path: str | Path) -> Recording:
    """The whole file (see :func:`read_recording`)."""
    return read_recording(path)


def read_recording(path: str | Path, topics: Iterable[str] | None = None, start_ns: int | None = None,
                   end_ns: int | None = None) -> Recording:
    """Channels, metadata and the messages on ``topics`` (None: all) with ``start_ns <= log_time < end_ns``.

    Raises :class:`RecordingError` for a file that is missing, is not MCAP or is corrupted (``.partial``: the
    messages before the damage).
    """
    recording = Recording(Path(path))
    wanted = None if topics is None else set(topics)
    try:
        for message in _messages(recording, wanted, start_ns, end_ns):
            recording.messages.append(message)
    except RecordingError as error:
        error.partial = recording
        raise
    return recording


def iter_messages(path: str | Path, topics: Iterable[str] | None = None, start_ns: int | None = None,
                  end_ns: int | None = None) -> Iterator[RecordedMessage]:
    """The messages of :func:`read_recording`, one at a time."""
    yield from _messages(Recording(Path(path)), None if topics is None else set(topics), start_ns, end_ns)


# -------------------------------------------------------------------------------------------------
def _messages(recording: Recording, topics: set[str] | None, start_ns: int | None,
              end_ns: int | None) -> Iterator[RecordedMessage]:
    path = recording.path
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(len(MAGIC))
            f.seek(max(0, size - len(MAGIC)))
            tail = f.read(len(MAGIC))
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read: {exc.strerror or exc}", path=str(path)) from None
    if head != MAGIC[: len(head)] or not head:
        raise RecordingError(f"{path}: not an MCAP file (no MCAP magic at offset 0)", path=str(path), offset=0)
    if size > 2 * len(MAGIC) and tail == MAGIC:
        indexed = _indexed(recording, topics, start_ns, end_ns)
        if indexed is not None:
            yield from indexed
            return
    yield from _streamed(recording, topics, start_ns, end_ns)


def _indexed(recording: Recording, topics: set[str] | None, start_ns: int | None,
             end_ns: int | None) -> list[RecordedMessage] | None:
    """All matching messages through the summary, or None if that fails (then the file is streamed)."""
    try:
        with open(recording.path, "rb") as f:
            reader = SeekingReader(f, validate_crcs=True)
            summary = reader.get_summary()
            if summary is None:
                return None
            channels = {}
            for channel in summary.channels.values():
                schema = summary.schemas.get(channel.schema_id)
                channels[channel.topic] = _info(channel, schema)
            metadata = {record.name: dict(record.metadata) for record in reader.iter_metadata()}
            messages = []
            for schema, channel, message in reader.iter_messages(
                    topics=None if topics is None else sorted(topics), starting_at=start_ns, ending_before=end_ns,
                    log_time_order=False):
                messages.append(_recorded(channel.topic, "" if schema is None else schema.name, message))
    except Exception:  # whatever fails (CRC, decompression, a damaged index): stream it and locate the damage
        return None
    recording.channels.update(channels)
    recording.metadata.update(metadata)
    return messages


def _streamed(recording: Recording, topics: set[str] | None, start_ns: int | None,
              end_ns: int | None) -> Iterator[RecordedMessage]:
    path = recording.path
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    recording.truncated = "the file has no footer: it was not closed (the recorder was killed or is still writing)"
    with open(path, "rb") as f:
        reader = StreamReader(f, emit_chunks=True, validate_crcs=True, record_size_limit=512 * 2**20)
        offset = len(MAGIC)  # where the record being read starts
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except (McapError, ValueError, struct.error, OverflowError, MemoryError) as exc:
                if not (_at_eof(f, reader) or isinstance(exc, EndOfFile)):
                    raise _corrupt(path, offset, exc) from None
                if offset < os.fstat(f.fileno()).st_size:
                    recording.truncated = (f"the file has no footer and ends inside the record at offset {offset} "
                                           "(cut off while writing)")
                return
            start, offset = offset, _position(reader)
            inner: Iterable[Any]
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception as exc:  # a CRC mismatch, a decompression error, garbage inside
                    raise _corrupt(path, start, exc, "chunk") from None
            else:
                inner = (record,)
            for item in inner:
                if isinstance(item, Schema):
                    schemas[item.id] = item
                elif isinstance(item, Channel):
                    channels[item.id] = item
                    recording.channels[item.topic] = _info(item, schemas.get(item.schema_id))
                elif isinstance(item, Metadata):
                    recording.metadata[item.name] = dict(item.metadata)
                elif isinstance(item, Footer):
                    recording.truncated = None
                elif isinstance(item, Message):
                    channel = channels.get(item.channel_id)
                    if channel is None:
                        raise _corrupt(path, start, ValueError(f"message on unknown channel {item.channel_id}"))
                    if topics is not None and channel.topic not in topics:
                        continue
                    if (start_ns is not None and item.log_time < start_ns) or (
                            end_ns is not None and item.log_time >= end_ns):
                        continue
                    schema = schemas.get(channel.schema_id)
                    yield _recorded(channel.topic, "" if schema is None else schema.name, item)


def _position(reader: StreamReader) -> int:
    return int(reader._stream.count)  # bytes consumed so far, the magic included (mcap has no public offset)


def _at_eof(f: Any, reader: StreamReader) -> bool:
    """True if the reader has consumed the file up to its end (a record cut off by the end of the file)."""
    try:
        return _position(reader) >= os.fstat(f.fileno()).st_size
    except (OSError, AttributeError):
        return False


def _corrupt(path: Path, offset: int, exc: BaseException, what: str = "record") -> RecordingError:
    return RecordingError(f"{path}: corrupted {what} at byte offset {offset}: {type(exc).__name__}: {exc}; "
                          "the messages before it are readable", path=str(path), offset=offset)


def _info(channel: Channel, schema: Schema | None) -> ChannelInfo:
    if schema is None:
        return ChannelInfo(channel.topic, channel.message_encoding, "", "", b"")
    return ChannelInfo(channel.topic, channel.message_encoding, schema.name, schema.encoding, bytes(schema.data))


def _recorded(topic: str, schema_name: str, message: Message) -> RecordedMessage:
    return RecordedMessage(topic, schema_name, bytes(message.data), message.log_time, message.publish_time,
                           message.sequence)


def describe(recording: Recording) -> list[str]:
    """``htmpc-stack info``: channels, counts, time range, metadata and whether the file is truncated."""
    lines = [f"{recording.path}: {'TRUNCATED: ' + recording.truncated if recording.truncated else 'finished'}"]
    span = recording.time_range_ns()
    counts = recording.counts()
    if span is None:
        lines.append("  no messages")
    else:
        lines.append(f"  {len(recording.messages)} messages over {(span[1] - span[0]) / 1e9:.3f} s "
                     f"(log time {span[0]} .. {span[1]} ns)")
    lines.append(f"  {len(recording.channels)} channels:")
    for topic in sorted(recording.channels):
        info = recording.channels[topic]
        lines.append(f"    {topic:<56} {info.schema_name or '(no schema)':<26} {counts.get(topic, 0):>8}")
    for name, values in sorted(recording.metadata.items()):
        lines.append(f"  metadata {name}:")
        for key, value in values.items():
            text = value if len(value) <= 200 and "\n" not in value else f"({len(value)} characters)"
            lines.append(f"    {key}: {text}")
    return lines
