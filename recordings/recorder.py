"""The recorder process: every message of the robot's key space into MCAP, as it was on the bus.

``python -m recordings.recorder --profile FILE [--name recorder]``: a :class:`~htmpc_stack.node.Node` (its
liveliness token gates the supervisor's next group, so the recording covers the run from the start; its
NodeStatus reports what it wrote). It subscribes to ``Keys(robot).everything`` (``<root>/**``: all
data, not the liveliness tokens) undecoded; the Zenoh callback only queues (key, payload, receive time) and a
writer thread writes them (:class:`~recordings.writer.RecordingWriter`), so reception never waits for the disk.

The intake is bounded: a payload above its key's cap (:func:`htmpc_stack.keys.payload_cap`, checked before it
is copied) is not recorded, and while the queue holds ``queue_max_messages`` messages or ``queue_max_mb`` of
payloads the new ones are dropped; both are counted (``oversized``, ``overflow``), logged sparingly, reported
in the NodeStatus (``dropped_messages``, and ``degraded`` with the counts as detail in a period where they
grew) and in the closing summary. Before issue 21 a peer's stream of 5 MB payloads grew the queue and the file
without bound (462 MB in one run).

What is written (the channel contract is in :mod:`recordings.channels`): each payload byte for byte, with
``log_time`` = receive time [ns, wall clock], ``publish_time`` = its ``stamp_ns`` and ``sequence`` = its ``seq``.
Only the type name is looked at: a payload naming a registered type opens its key's channel with that type's
schema; a payload that is malformed (not JSON, an unknown type, another type than the key's channel) is still
recorded, on its key's channel (publish time = receive time, sequence 0 where it has none): recording what was on
the bus is the point. A key whose payloads never named a known type gets a channel without schema when the file
closes (its payloads are held until then, at most :data:`MAX_HELD` per key). Publisher attachments are ignored.
With ``foxglove: true`` the stack's view of the robot is also converted to Foxglove well-known channels
(``/foxglove/...``, :func:`recordings.channels.foxglove_messages`).

Settings (profile ``processes.recorder.settings``): ``dir`` (default ``results/recordings``; the environment
variable ``HTMPC_RECORD_DIR`` overrides both), ``rotate_mb`` / ``rotate_s`` (0: never rotate), ``flush_interval_s``
(1.0), ``chunk_kb`` (256), ``foxglove`` (true), ``live_view`` (false), ``live_view_port`` (8765),
``queue_max_messages`` (20 000: ten seconds of the stack's traffic) and ``queue_max_mb`` (64): with
``live_view: true`` the messages also go to ``recordings.live_view.LiveView`` on 127.0.0.1.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import json
import logging
import os
import queue
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import zenoh

from htmpc_stack.keys import new_run_id, payload_cap, run_id_from_environment
from htmpc_stack.launch import node_main
from htmpc_stack.messages import MESSAGE_TYPES, MessageError, decode
from htmpc_stack.node import Node, NodeConfig
from htmpc_stack.profile import load_profile
from recordings.channels import ChannelSpec, converts, foxglove_messages, payload_header, stack_channel, untyped_channel
from recordings.writer import RecordingWriter
from stackbase.checks import Boolean, Integer, Number, Text
from stackbase.settings import setting

log = logging.getLogger(__name__)

RECORD_DIR_ENV = "HTMPC_RECORD_DIR"
"""Environment variable that overrides the recorder's ``dir`` setting."""
DEFAULT_DIR = "results/recordings"
MAX_HELD = 1000
"""Payloads held per key whose payloads have not named a known type yet."""
PROJECT = "htmpc-stack"
DROP_LOG_PERIOD_S = 1.0
"""At most one log line per this period about dropped payloads [s]."""


@dataclass(frozen=True, kw_only=True)
class RecorderConfig(NodeConfig):
    """Settings of the recorder (see the module docstring); ``rate_hz`` is its housekeeping loop [Hz]."""

    rate_hz: float = 10.0
    dir: str = setting(Text(r"(?s).+", "naming a folder"), DEFAULT_DIR,
                       f"folder of the MCAP files (the environment variable {RECORD_DIR_ENV} overrides it)")
    rotate_mb: float = setting(Number(lo=0.0, unit="MB"), 0.0, "start a new file at this size (0: never)")
    rotate_s: float = setting(Number(lo=0.0, unit="s"), 0.0, "start a new file after this time (0: never)")
    flush_interval_s: float = setting(Number(lo=0.0, lo_open=True, unit="s"), 1.0, "write to the disk this often")
    chunk_kb: int = setting(Integer(lo=1, hi=64 * 1024, unit="KiB"), 256, "MCAP chunk size")
    foxglove: bool = setting(Boolean(), True, "also write the stack's view as Foxglove well-known channels")
    live_view: bool = setting(Boolean(), False, "also send the messages to the live view on 127.0.0.1")
    live_view_port: int = setting(Integer(lo=1, hi=65535), 8765, "the live view's port")
    queue_max_messages: int = setting(Integer(lo=1), 20_000,
                                      "messages queued for the writer before new ones are dropped (ten seconds "
                                      "of the stack's traffic)")
    queue_max_mb: float = setting(Number(lo=0.0, lo_open=True, unit="MB"), 64.0,
                                  "payloads queued for the writer before new ones are dropped")

    @property
    def directory(self) -> Path:
        """Where the files go: ``HTMPC_RECORD_DIR`` if set, else ``dir``."""
        return Path(os.environ.get(RECORD_DIR_ENV) or self.dir)


def run_metadata(profile_path: Path | None, run: str, robot: str, started_ns: int,
                 own: RecorderConfig | None = None) -> dict[str, dict[str, str]]:
    """The MCAP metadata records: ``profile`` (path, YAML text), ``settings`` (each process's, as JSON; the
    recorder's own as in effect, defaults included), ``project`` (version, git commit if known) and ``run`` (id,
    robot, start time)."""
    metadata: dict[str, dict[str, str]] = {
        "run": {"run_id": run, "robot": robot, "start_time_ns": str(started_ns),
                "start_time": datetime.fromtimestamp(started_ns / 1e9, UTC).isoformat()},
        "project": project_info(),
    }
    if profile_path is not None:
        metadata["profile"] = {"path": str(profile_path.resolve()), "yaml": profile_path.read_text(encoding="utf-8")}
        profile = load_profile(profile_path)
        metadata["settings"] = {name: json.dumps(spec.settings, sort_keys=True, default=str)
                                for name, spec in profile.processes.items()}
    if own is not None:
        effective = {f.name: getattr(own, f.name) for f in dataclasses.fields(own)
                     if f.name not in ("name", "robot", "session")}
        metadata.setdefault("settings", {})[own.name] = json.dumps(effective, sort_keys=True, default=str)
    return metadata


def project_info() -> dict[str, str]:
    """The package version and, where the source is a git checkout, its commit (``-dirty`` if modified)."""
    try:
        version = importlib.metadata.version(PROJECT)
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    info = {"name": PROJECT, "version": version}
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                                timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
        info["git_commit"] = commit + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return info


class McapRecorder(Node):
    """The recorder node (see the module docstring)."""

    def __init__(self, config: RecorderConfig, profile_path: Path | None = None) -> None:
        self.run_id = run_id_from_environment() or new_run_id()
        started_ns = time.time_ns()
        rotate_bytes = int(config.rotate_mb * 1e6) if config.rotate_mb > 0 else None
        self.writer = RecordingWriter(
            config.directory, run=self.run_id, chunk_size=config.chunk_kb * 1024,
            flush_interval_s=config.flush_interval_s, rotate_bytes=rotate_bytes,
            rotate_s=config.rotate_s if config.rotate_s > 0 else None,
            metadata=run_metadata(profile_path, self.run_id, config.robot, started_ns, own=config))
        print(f"recorder: recording to {self.writer.path}", flush=True)
        self._queue: queue.SimpleQueue[tuple[str, bytes, int] | None] = queue.SimpleQueue()
        self._accepting = True
        self.received = 0
        self.recorded = 0
        self.malformed = 0
        self.max_queue = 0
        self._intake = threading.Lock()  # the queue's depth: Zenoh's threads add, the writer thread takes
        self._queued = 0
        self._queued_bytes = 0
        self._queue_max = config.queue_max_messages
        self._queue_max_bytes = int(config.queue_max_mb * 1e6)
        self._caps: dict[str, int] = {}
        self.overflow = 0
        """Payloads dropped because the queue was full."""
        self.oversized = 0
        """Payloads not recorded because they exceeded their key's cap."""
        self._drops_logged_at = -1e9
        self._drops_reported = 0
        self._channels: dict[str, int] = {}  # key -> writer channel id
        self._types: dict[str, str] = {}  # key -> its channel's type name
        self._held: dict[str, list[tuple[bytes, int]]] = {}
        self._fox_seq: dict[str, int] = {}
        self._mismatch_logged: set[str] = set()
        self._live: Any = None
        self._live_failed = False
        self._error: BaseException | None = None
        super().__init__(config)
        self.config: RecorderConfig = config
        try:
            self._writer_thread = threading.Thread(target=self._write_loop, name="recorder-writer", daemon=True)
            self._writer_thread.start()
            self.subscribe_raw(self.keys.everything, self._on_sample)
        except BaseException:
            self.writer.close()
            raise

    # Zenoh's thread: only queue, within the bounds.
    def _on_sample(self, sample: zenoh.Sample) -> None:
        if sample.kind != zenoh.SampleKind.PUT or not self._accepting:
            return
        key, size = str(sample.key_expr), len(sample.payload)
        cap = self._caps.get(key)
        if cap is None:
            cap = self._caps[key] = payload_cap(key)
        with self._intake:
            if size > cap:
                self.oversized += 1
                why = f"a payload of {size} bytes on {key} exceeds its cap ({cap} bytes)"
            elif self._queued >= self._queue_max or self._queued_bytes + size > self._queue_max_bytes:
                self.overflow += 1
                why = (f"the queue is full ({self._queued} messages, {self._queued_bytes} bytes; limits "
                       f"{self._queue_max}, {self._queue_max_bytes})")
            else:
                self._queued += 1
                self._queued_bytes += size
                why = None
        if why is None:
            self._queue.put((key, sample.payload.to_bytes(), time.time_ns()))
            return
        now = time.monotonic()
        if now - self._drops_logged_at >= DROP_LOG_PERIOD_S:
            self._drops_logged_at = now
            log.warning("not recorded: %s (%d oversized, %d dropped on a full queue so far)", why, self.oversized,
                        self.overflow)

    # The writer thread.
    def _write_loop(self) -> None:
        try:
            while True:
                try:
                    item = self._queue.get(timeout=min(0.1, self.writer.flush_interval_s / 4))
                except queue.Empty:
                    self.writer.maybe_flush()
                    continue
                if item is None:
                    break
                with self._intake:
                    self.max_queue = max(self.max_queue, self._queued)
                    self._queued -= 1
                    self._queued_bytes -= len(item[1])
                self._record(*item)
                self.writer.maybe_flush()
        except BaseException as error:  # a full disk, a bug: the node reports it and the supervisor sees it
            self._error = error
            log.exception("the recorder's writer failed; stopping")
            self.stop()

    def _record(self, key: str, payload: bytes, received_ns: int) -> None:
        self.received += 1
        header = payload_header(payload)
        channel = self._channels.get(key)
        if channel is None:
            if header.type_name is None:
                held = self._held.setdefault(key, [])
                if len(held) < MAX_HELD:
                    held.append((payload, received_ns))
                self.malformed += 1
                return
            channel = self._open_channel(key, stack_channel(key, header.type_name))
            self._types[key] = header.type_name
            for old_payload, old_ns in self._held.pop(key, []):
                self._write(key, channel, old_payload, old_ns, payload_header(old_payload))
        elif header.type_name != self._types.get(key):
            self.malformed += 1
            if key not in self._mismatch_logged:
                self._mismatch_logged.add(key)
                log.warning("%s: a payload of type %s on a %s channel (recorded as it is; said once per key)",
                            key, header.type_name or "(malformed)", self._types.get(key, "untyped"))
        self._write(key, channel, payload, received_ns, header)
        if self.config.foxglove and header.type_name is not None and converts(key, self.keys):
            try:
                message = decode(payload, MESSAGE_TYPES[header.type_name])
            except MessageError:
                return  # recorded raw above; not drawn
            for spec, data in foxglove_messages(key, message, self.keys):
                fox = self._channels.get(spec.topic)
                if fox is None:
                    fox = self._open_channel(spec.topic, spec)
                seq = self._fox_seq.get(spec.topic, 0)
                self._fox_seq[spec.topic] = seq + 1
                self.writer.write(fox, data, log_time_ns=received_ns, publish_time_ns=message.stamp_ns, sequence=seq)
                self._live_log(spec.topic, data, received_ns)

    def _write(self, key: str, channel: int, payload: bytes, received_ns: int, header: Any) -> None:
        stamp = header.stamp_ns if header.stamp_ns is not None else received_ns
        self.writer.write(channel, payload, log_time_ns=received_ns, publish_time_ns=stamp,
                          sequence=header.seq or 0)
        self.recorded += 1
        self._live_log(key, payload, received_ns)

    def _open_channel(self, topic: str, spec: ChannelSpec) -> int:
        channel = self.writer.add_channel(spec)
        self._channels[topic] = channel
        live = self._live_view()
        if live is not None:
            try:
                live.add_channel(spec.topic, spec.schema_name, spec.schema_encoding, spec.schema)
            except Exception:
                self._live_broken()
        return channel

    def _live_view(self) -> Any:
        if not self.config.live_view or self._live_failed:
            return None
        if self._live is None:
            try:
                from recordings.live_view import LiveView  # only when asked for: it starts a server
                self._live = LiveView(host="127.0.0.1", port=self.config.live_view_port)
                log.info("live view on ws://127.0.0.1:%d", self.config.live_view_port)
            except Exception:
                self._live_broken()
                return None
        return self._live

    def _live_log(self, topic: str, payload: bytes, received_ns: int) -> None:
        live = self._live_view()
        if live is not None:
            try:
                live.log(topic, payload, received_ns)
            except Exception:
                self._live_broken()

    def _live_broken(self) -> None:
        log.warning("the live view failed; recording goes on without it", exc_info=True)
        self._live_failed = True

    @property
    def dropped_messages(self) -> int:
        """Rejected payloads of the node's own subscriptions, and the payloads not recorded (oversized, queue
        full), since start."""
        with self._intake:
            dropped = self.oversized + self.overflow
        return super().dropped_messages + dropped

    # The node's loop thread.
    def degraded(self) -> bool:
        """The writer failed, or payloads were dropped in the period."""
        with self._intake:
            dropped = self.oversized + self.overflow
        grew, self._drops_reported = dropped > self._drops_reported, dropped
        return self._error is not None or grew

    def status_detail(self) -> str | None:
        if self._error is not None:
            return f"writer failed: {self._error}"
        with self._intake:
            oversized, overflow = self.oversized, self.overflow
        if oversized or overflow:
            return (f"not recorded so far: {oversized} payloads above their key's cap, {overflow} on a full queue "
                    f"(limits {self._queue_max} messages, {self._queue_max_bytes / 1e6:g} MB)")
        return None

    def on_shutdown(self) -> None:
        self._accepting = False
        self._queue.put(None)
        self._writer_thread.join(timeout=60.0)
        for key, held in self._held.items():  # keys that never named a known type: a channel without schema
            channel = self._open_channel(key, untyped_channel(key))
            for payload, received_ns in held:
                self._write(key, channel, payload, received_ns, payload_header(payload))
        self._held.clear()
        paths = self.writer.close()
        if self._live is not None:
            try:
                self._live.close()
            except Exception:
                log.warning("closing the live view failed", exc_info=True)
        log.info("recorded %d messages (%d received, %d malformed, queue at most %d; not recorded: %d above their "
                 "key's cap, %d on a full queue) in %s", self.recorded, self.received, self.malformed, self.max_queue,
                 self.oversized, self.overflow, ", ".join(map(str, paths)))
        dropped = (f" (not recorded: {self.oversized} above their key's cap, {self.overflow} on a full queue)"
                   if self.oversized or self.overflow else "")
        print(f"recorder: recorded {self.recorded} messages{dropped} in {', '.join(map(str, paths))}", flush=True)


def main(argv: list[str] | None = None) -> int:
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--profile")
    known, _ = pre.parse_known_args(sys.argv[1:] if argv is None else argv)
    profile_path = Path(known.profile) if known.profile else None
    return node_main("Record every message of the robot's key space into MCAP files.", "recorder", RecorderConfig,
                     lambda config: McapRecorder(config, profile_path), argv, missing_ok=True)


if __name__ == "__main__":
    sys.exit(main())
