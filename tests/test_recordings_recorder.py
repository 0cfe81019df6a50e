"""The recorder as a real process, recording from a publisher over Zenoh: a clean stop, a SIGKILL."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import types
from pathlib import Path

import pytest
from helpers import LEASE_MS, FakeSample, wait_until
from test_recordings_writer import js_counts

from htmpc_stack.keys import Keys
from htmpc_stack.messages import BasePose, TrackedBody
from htmpc_stack.node import Publisher
from recordings.reader import read_recording

KEYS = Keys("mm1")
RUN = "rrectest"
PROBE = f"{KEYS.root}/probe"
JUNK = f"{KEYS.root}/junk/key"


@pytest.fixture
def recorder(router, observer, tmp_path):
    """A recorder process (flush every 0.2 s) recording into tmp_path/rec; yields (process, record dir)."""
    profile = tmp_path / "profile.yaml"
    profile.write_text(textwrap.dedent(f"""\
        robot: mm1
        router: {router}
        lease_ms: {LEASE_MS}
        groups: [[recorder]]
        processes:
          recorder:
            module: recordings.recorder
            settings: {{flush_interval_s: 0.2, foxglove: true}}
        """))
    record_dir = tmp_path / "rec"
    env = {**os.environ, "HTMPC_RECORD_DIR": str(record_dir), "HTMPC_RUN_ID": RUN}
    process = subprocess.Popen([sys.executable, "-m", "recordings.recorder", "--profile", str(profile)], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        def alive() -> bool:
            assert process.poll() is None, process.communicate()[0]
            return any(r.ok is not None for r in observer.liveliness().get(KEYS.alive("recorder", RUN), timeout=0.5))

        wait_until(alive, "the recorder's liveliness token", timeout_s=60.0)
        path = record_dir / f"{RUN}-0.mcap"

        probe = BasePose(stamp_ns=time.time_ns(), seq=0, x=0.0, y=0.0, yaw=0.0).encode()

        def probe_recorded() -> bool:  # its subscription reaches us: a probe put ends up in the file
            observer.put(PROBE, probe)
            time.sleep(0.3)
            return path.exists() and PROBE in read_recording(path).counts()

        wait_until(probe_recorded, "the recorder to record a probe", timeout_s=60.0)
        yield process, path
    finally:
        if process.poll() is None:
            process.kill()  # by its PID: only the process this fixture started
        process.communicate(timeout=30)


def publish(observer, n: int, start: int = 0) -> None:
    pose = Publisher(observer, KEYS.state_base_pose, BasePose, time.time_ns, express=False, block=True)
    for i in range(start, start + n):
        pose.publish(x=0.001 * i, y=0.0, yaw=0.0)
        if i % 100 == 99:
            time.sleep(0.01)


def pose_count(path: Path) -> int:
    return read_recording(path).counts().get(KEYS.state_base_pose, 0)


def test_a_clean_stop_finishes_the_file_with_everything_on_the_bus(recorder, observer):
    process, path = recorder
    publish(observer, 2000)
    observer.put(KEYS.state_base_pose, b"garbage: not json")  # malformed: recorded all the same
    observer.put(JUNK, b"never a known type")  # a key with no known type: a channel without schema
    body = TrackedBody(stamp_ns=time.time_ns(), seq=3, name="person_1", position=(1.0, 2.0, 1.7),
                       quaternion=(0.0, 0.0, 0.0, 1.0))
    observer.put(KEYS.mocap_body("person_1"), body.encode())
    wait_until(lambda: pose_count(path) == 2001, "2001 payloads on state/base/pose in the file", timeout_s=60.0)
    process.send_signal(signal.SIGINT)
    out, _ = process.communicate(timeout=60)
    assert process.returncode == 0, out
    assert f"recording to {path}" in out and f"in {path}" in out
    recording = read_recording(path)
    assert recording.truncated is None
    counts = recording.counts()
    assert counts[KEYS.state_base_pose] == 2001  # nothing dropped in a burst of 2000
    assert counts["/foxglove/tf"] == counts["/foxglove/base_pose"] == 2000
    assert counts["/foxglove/bodies/person_1"] == 1 and counts[JUNK] == 1
    assert recording.channels[JUNK].schema_name == ""
    assert recording.channels[KEYS.state_base_pose].schema_name == "BasePose"
    poses = [m for m in recording.messages if m.topic == KEYS.state_base_pose]
    assert [m.sequence for m in poses[:2000]] == list(range(2000))
    assert poses[-1].data == b"garbage: not json"
    first = json.loads(poses[0].data)
    assert poses[0].publish_time_ns == first["stamp_ns"] and poses[0].log_time_ns >= first["stamp_ns"]
    assert set(recording.metadata) == {"profile", "settings", "project", "run"}
    assert recording.metadata["run"]["run_id"] == RUN
    assert "recordings.recorder" in recording.metadata["profile"]["yaml"]
    assert json.loads(recording.metadata["settings"]["recorder"])["flush_interval_s"] == 0.2
    assert recording.metadata["project"]["version"]
    js = js_counts(path)
    assert js["counts"] == counts


def test_a_sigkilled_recorder_leaves_a_file_readable_up_to_its_last_flush(recorder, observer):
    process, path = recorder
    publish(observer, 500)
    wait_until(lambda: pose_count(path) == 500, "500 poses flushed to the file", timeout_s=60.0)
    process.kill()
    process.communicate(timeout=30)
    recording = read_recording(path)
    assert recording.truncated is not None and "not closed" in recording.truncated
    poses = [m for m in recording.messages if m.topic == KEYS.state_base_pose]
    assert [m.sequence for m in poses] == list(range(500))
    assert recording.metadata["run"]["run_id"] == RUN


class FakeLiveView:
    """Stands in for ``recordings.live_view.LiveView`` (written separately): records the calls."""

    instances: list[FakeLiveView] = []

    def __init__(self, *, host: str, port: int) -> None:
        self.host, self.port = host, port
        self.channels: dict[str, tuple[str, str, bytes]] = {}
        self.logged: list[tuple[str, bytes, int]] = []
        self.closed = False
        FakeLiveView.instances.append(self)

    def add_channel(self, topic: str, schema_name: str, schema_encoding: str, schema: bytes) -> None:
        self.channels[topic] = (schema_name, schema_encoding, schema)

    def log(self, topic: str, payload: bytes, log_time_ns: int) -> None:
        self.logged.append((topic, payload, log_time_ns))

    def close(self) -> None:
        self.closed = True


def test_live_view_gets_every_channel_and_message_when_asked_for(router, observer, tmp_path, monkeypatch):
    from helpers import fast_peer, running

    from recordings.recorder import McapRecorder, RecorderConfig

    module = types.ModuleType("recordings.live_view")
    module.LiveView = FakeLiveView  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "recordings.live_view", module)
    monkeypatch.setenv("HTMPC_RECORD_DIR", str(tmp_path))
    config = RecorderConfig(name="recorder", session=fast_peer(router), live_view=True, live_view_port=18765,
                            flush_interval_s=0.2)
    node = McapRecorder(config)
    with running(node):
        pose = BasePose(stamp_ns=time.time_ns(), seq=0, x=0.0, y=0.0, yaw=0.0).encode()
        wait_until(lambda: FakeLiveView.instances and any(t == KEYS.state_base_pose
                                                           for t, _, _ in FakeLiveView.instances[0].logged),
                   "a pose in the live view", timeout_s=30.0, retry=lambda: observer.put(KEYS.state_base_pose, pose))
    (live,) = FakeLiveView.instances
    assert (live.host, live.port) == ("127.0.0.1", 18765) and live.closed
    assert live.channels[KEYS.state_base_pose][:2] == ("BasePose", "jsonschema")
    assert live.channels["/foxglove/tf"][0] == "foxglove.FrameTransform"
    assert any(t == "/foxglove/tf" for t, _, _ in live.logged)
    assert read_recording(node.writer.path).counts()[KEYS.state_base_pose] >= 1


def test_the_recorder_does_not_import_the_live_view_unless_asked(router, tmp_path, monkeypatch):
    from helpers import fast_peer

    from recordings.recorder import McapRecorder, RecorderConfig

    monkeypatch.setitem(sys.modules, "recordings.live_view", None)  # importing it would fail
    monkeypatch.setenv("HTMPC_RECORD_DIR", str(tmp_path))
    node = McapRecorder(RecorderConfig(name="recorder", session=fast_peer(router)))
    try:
        assert node._live_view() is None and not node._live_failed  # an import attempt would have failed
    finally:
        node.close()
    assert read_recording(node.writer.path).truncated is None


def test_the_recorders_intake_is_bounded_and_what_it_drops_is_counted(router, tmp_path, monkeypatch):
    """Issue 21: a peer's stream of 5 MB payloads went into the queue and the file without bound (462 MB). Now a
    payload above its key's cap is not recorded and a full queue drops the newcomers; both are counted."""
    import threading

    from helpers import fast_peer

    from recordings.recorder import McapRecorder, RecorderConfig

    monkeypatch.setenv("HTMPC_RECORD_DIR", str(tmp_path))
    node = McapRecorder(RecorderConfig(name="recorder", session=fast_peer(router), queue_max_messages=50,
                                       queue_max_mb=1.0))
    release = threading.Event()
    record = node._record
    monkeypatch.setattr(node, "_record", lambda *item: (release.wait(30.0), record(*item)))  # a stalled disk
    pose = BasePose(stamp_ns=time.time_ns(), seq=0, x=0.0, y=0.0, yaw=0.0).encode()
    huge = pose[:-1] + b" " * 5_000_000 + b"}"  # valid JSON, a valid BasePose, 5 MB
    try:
        for _ in range(20):
            node._on_sample(FakeSample(KEYS.state_base_pose, huge))  # type: ignore[arg-type]
        assert node.oversized == 20 and node._queued == 0
        for _ in range(200):
            node._on_sample(FakeSample(KEYS.state_base_pose, pose))  # type: ignore[arg-type]
        assert node._queued == 50 and node.overflow == 200 - 50  # 1 may sit in the writer: the bound holds
        window = b'{"type":"TaskWindow","stamp_ns":1,"seq":0,"l_o":0,"tasks":[]}' + b" " * 600_000
        node._on_sample(FakeSample(KEYS.plan_tasks, window))  # type: ignore[arg-type]  # under the window's cap
        assert node.overflow == 151  # but the queue is full
        assert node.dropped_messages >= 171 and node.degraded()
        assert "20 payloads above their key's cap, 151 on a full queue" in (node.status_detail() or "")
        assert not node.degraded()  # nothing more dropped since the last status
    finally:
        release.set()
        node.close()
    recording = read_recording(node.writer.path)
    assert recording.counts()[KEYS.state_base_pose] == node.recorded <= 51
    assert node.writer.path.stat().st_size < 1_000_000
