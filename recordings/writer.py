"""``RecordingWriter``: MCAP files of a run, crash-safe to within a flush interval, rotated by size or time.

Layout: ``<dir>/<run>-<n>.mcap``, ``n`` = 0, 1, ... Every file is self-contained: it starts with the
header, then the metadata records and, as soon as they are used, the schemas and channels (MCAP repeats
them inside each chunk too), and :meth:`RecordingWriter.close` (or a rotation) ends it with the summary
(schemas, channels, statistics, chunk and metadata indexes) and the footer.

Crash safety: messages collect in a chunk of at most ``chunk_size`` bytes (uncompressed); a chunk is
closed, compressed (zstd), written and flushed to the operating system when it is full and at the latest
``flush_interval_s`` after its first message (:meth:`RecordingWriter.maybe_flush`, called by the owner at
least that often, also when nothing arrives). A SIGKILLed recorder therefore loses at most the last
``flush_interval_s`` of messages: its file has no summary, and :func:`recordings.reader.read_recording`
reads it by streaming and says it is truncated. Flushing is to the OS (survives the process), not fsync
(a power cut can lose more).

Not thread-safe: one thread writes (the recorder's writer thread).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO

from mcap.writer import CompressionType, Writer

from recordings.channels import ChannelSpec
from recordings.errors import RecordingError

log = logging.getLogger(__name__)

DEFAULT_CHUNK_SIZE = 256 * 1024
"""Uncompressed bytes per chunk: small, so a crash loses little and a reader finds a message fast."""
DEFAULT_FLUSH_INTERVAL_S = 1.0
COMPRESSION = CompressionType.ZSTD
"""Chunk compression: zstd (the MCAP default; the TypeScript reader's ``@mcap/support`` decompresses it)."""
PROFILE = ""
"""MCAP header profile: none (the messages are JSON with JSON Schemas, not a ROS profile)."""
LIBRARY = "htmpc-stack recordings"


class RecordingWriter:
    """Write messages into ``<dir>/<run>-<n>.mcap``.

    Args:
        directory: folder of the files (created).
        run: run id, the files' name stem.
        chunk_size: uncompressed bytes after which a chunk is closed.
        flush_interval_s: a chunk is written and flushed at most this long after its first message [s].
        rotate_bytes: start the next file once the current one has this many bytes on disk (None: never).
        rotate_s: start the next file once the current one is this old [s] (None: never).
        metadata: MCAP metadata records (name -> string map) written at the start of every file.
        clock: monotonic clock [s] for the flush and rotation times (tests pass their own).
    """

    def __init__(self, directory: str | Path, *, run: str, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S, rotate_bytes: int | None = None,
                 rotate_s: float | None = None, metadata: Mapping[str, Mapping[str, str]] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if chunk_size < 1 or flush_interval_s <= 0:
            raise RecordingError(f"chunk_size must be >= 1 and flush_interval_s > 0, got {chunk_size}, "
                                 f"{flush_interval_s}")
        if (rotate_bytes is not None and rotate_bytes < 1) or (rotate_s is not None and rotate_s <= 0):
            raise RecordingError(f"rotate_bytes and rotate_s must be positive or None, got {rotate_bytes}, "
                                 f"{rotate_s}")
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.run = run
        self.chunk_size = chunk_size
        self.flush_interval_s = flush_interval_s
        self.rotate_bytes = rotate_bytes
        self.rotate_s = rotate_s
        self.metadata = {name: dict(values) for name, values in (metadata or {}).items()}
        self._clock = clock
        self._channels: list[ChannelSpec] = []  # by id - 1 (MCAP channel ids from 1)
        self._by_topic: dict[str, int] = {}
        self.paths: list[Path] = []
        """Every file written, in order; the last is the one being written until :meth:`close`."""
        self.messages = 0
        """Messages written, over all files."""
        self._file: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._file_ids: dict[int, int] = {}  # our channel id -> its id in the current file
        self._schema_ids: dict[tuple[str, str, bytes], int] = {}
        self._opened_at = 0.0
        self._file_messages = 0
        self._pending_since: float | None = None  # first unflushed message of the current chunk [s]
        self._closed = False
        self._open_next()

    @property
    def path(self) -> Path:
        """The file being written (the last one after :meth:`close`)."""
        return self.paths[-1]

    def add_channel(self, spec: ChannelSpec) -> int:
        """Register a channel (idempotent per topic); its id for :meth:`write`."""
        existing = self._by_topic.get(spec.topic)
        if existing is not None:
            return existing
        self._channels.append(spec)
        channel_id = len(self._channels)
        self._by_topic[spec.topic] = channel_id
        return channel_id

    def channel_id(self, topic: str) -> int | None:
        return self._by_topic.get(topic)

    def write(self, channel_id: int, data: bytes, *, log_time_ns: int, publish_time_ns: int,
              sequence: int = 0) -> None:
        """Add one message (to the next file if a rotation is due); closes the chunk when it is full."""
        if self._closed:
            raise RecordingError(f"{self.path}: the recording is closed")
        self._maybe_rotate()
        writer = self._current()
        file_id = self._file_ids.get(channel_id)
        if file_id is None:
            file_id = self._register(writer, channel_id)
        if self._pending_since is None:
            self._pending_since = self._clock()
        writer.add_message(file_id, log_time=log_time_ns, data=data, publish_time=publish_time_ns,
                           sequence=sequence & 0xFFFFFFFF)
        self.messages += 1
        self._file_messages += 1

    def maybe_flush(self) -> bool:
        """Close and flush the chunk if its first message is ``flush_interval_s`` old; rotate if due.

        Call at least every ``flush_interval_s``. True if it flushed.
        """
        if self._closed:
            return False
        flushed = False
        if self._pending_since is not None and self._clock() - self._pending_since >= self.flush_interval_s:
            self.flush()
            flushed = True
        self._maybe_rotate()
        return flushed

    def flush(self) -> None:
        """Write the chunk in progress and flush the file to the OS now."""
        if self._writer is not None:
            self._writer.flush()
        self._pending_since = None

    def close(self) -> list[Path]:
        """Finish the current file (summary, indexes, footer); idempotent. The files written."""
        if not self._closed:
            self._closed = True
            self._finish()
        return list(self.paths)

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    # ---------------------------------------------------------------------------------------------
    def _current(self) -> Writer:
        assert self._writer is not None
        return self._writer

    def _register(self, writer: Writer, channel_id: int) -> int:
        spec = self._channels[channel_id - 1]
        schema_id = 0
        if spec.schema_name:
            schema_key = (spec.schema_name, spec.schema_encoding, spec.schema)
            schema_id = self._schema_ids.get(schema_key, 0)
            if schema_id == 0:
                schema_id = writer.register_schema(spec.schema_name, spec.schema_encoding, spec.schema)
                self._schema_ids[schema_key] = schema_id
        file_id = writer.register_channel(spec.topic, spec.message_encoding, schema_id)
        self._file_ids[channel_id] = file_id
        return file_id

    def _open_next(self) -> None:
        path = self.directory / f"{self.run}-{len(self.paths)}.mcap"
        if path.exists():
            raise RecordingError(f"{path} exists already: a recording is never overwritten")
        self._file = open(path, "xb")  # noqa: SIM115  (open until the rotation or close)
        self._writer = Writer(self._file, chunk_size=self.chunk_size, compression=COMPRESSION)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        for name, values in self.metadata.items():
            self._writer.add_metadata(name, values)
        self._file.flush()
        self._file_ids = {}
        self._schema_ids = {}
        self._opened_at = self._clock()
        self._pending_since = None
        self._file_messages = 0
        self.paths.append(path)
        log.info("recording to %s", path)

    def _finish(self) -> None:
        if self._writer is not None and self._file is not None:
            self._writer.finish()
            self._file.close()
            log.info("closed %s", self.path)
        self._writer = None
        self._file = None

    def _maybe_rotate(self) -> None:
        if self._file is None:
            return
        due = (self.rotate_s is not None and self._clock() - self._opened_at >= self.rotate_s) or (
            self.rotate_bytes is not None and self._file.tell() >= self.rotate_bytes)
        if due and self._file_messages > 0:
            self._finish()
            self._open_next()

