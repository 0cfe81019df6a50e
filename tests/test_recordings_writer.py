"""RecordingWriter and the reader: whole files, rotation, truncated and corrupted files, the second reader."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

from htmpc_stack.messages import SCHEMA_ENCODING, ArmJointState, BasePose, schema_json
from recordings.channels import stack_channel, untyped_channel
from recordings.errors import RecordingError
from recordings.reader import iter_messages, read_recording
from recordings.writer import RecordingWriter

T0 = 1_700_000_000_000_000_000
POSE_KEY = "htmpc/@v1/mm1/state/base/pose"
ARM_KEY = "htmpc/@v1/mm1/state/arm/joints"
JS_DIR = Path(__file__).parent / "mcap_js"


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def write_run(directory: Path, n: int = 300, **options) -> tuple[RecordingWriter, list[bytes]]:
    writer = RecordingWriter(directory, run="rtest", metadata={"run": {"run_id": "rtest"}}, **options)
    pose = writer.add_channel(stack_channel(POSE_KEY, "BasePose"))
    arm = writer.add_channel(stack_channel(ARM_KEY, "ArmJointState"))
    payloads = []
    for i in range(n):
        msg = BasePose(stamp_ns=T0 + i * 1000, seq=i, x=0.01 * i, y=0.0, yaw=0.1)
        payloads.append(msg.encode())
        writer.write(pose, payloads[-1], log_time_ns=T0 + i * 1000 + 7, publish_time_ns=msg.stamp_ns, sequence=i)
        arm_msg = ArmJointState(stamp_ns=T0 + i * 1000, seq=i, q=(0.1,) * 6, qd=(0.0,) * 6)
        writer.write(arm, arm_msg.encode(), log_time_ns=T0 + i * 1000 + 9, publish_time_ns=arm_msg.stamp_ns,
                     sequence=i)
    return writer, payloads


def test_a_finished_file_reads_back_whole_with_the_mcap_reader(tmp_path):
    writer, payloads = write_run(tmp_path)
    (path,) = writer.close()
    assert path == tmp_path / "rtest-0.mcap"
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 600
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["BasePose"].encoding == SCHEMA_ENCODING and schemas["BasePose"].data == schema_json(BasePose)
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == {POSE_KEY, ARM_KEY} and topics[POSE_KEY].message_encoding == "json"
        assert {m.name: m.metadata for m in reader.iter_metadata()} == {"run": {"run_id": "rtest"}}
        got = [(c.topic, m) for _, c, m in reader.iter_messages(topics=[POSE_KEY])]
    assert [m.data for _, m in got] == payloads
    assert [m.sequence for _, m in got] == list(range(300))
    assert got[5][1].log_time == T0 + 5007 and got[5][1].publish_time == T0 + 5000
    recording = read_recording(path)
    assert recording.truncated is None and recording.counts() == {POSE_KEY: 300, ARM_KEY: 300}
    assert recording.metadata == {"run": {"run_id": "rtest"}}
    assert recording.channels[ARM_KEY].schema_name == "ArmJointState"
    window = list(iter_messages(path, topics=[POSE_KEY], start_ns=T0 + 10_000, end_ns=T0 + 20_000))
    assert [m.sequence for m in window] == list(range(10, 20))


def test_flush_interval_closes_the_chunk_and_an_unfinished_file_reads_by_streaming(tmp_path):
    clock = FakeClock()
    writer, _ = write_run(tmp_path, n=50, clock=clock, flush_interval_s=1.0)
    assert not writer.maybe_flush()  # the chunk is younger than the interval
    clock.t = 1.0
    assert writer.maybe_flush()
    shutil.copy(writer.path, tmp_path / "killed.mcap")  # what a SIGKILL leaves: no summary
    writer.close()
    recording = read_recording(tmp_path / "killed.mcap")
    assert recording.truncated is not None and "not closed" in recording.truncated
    assert recording.counts() == {POSE_KEY: 50, ARM_KEY: 50}
    assert recording.metadata == {"run": {"run_id": "rtest"}}


def test_a_file_cut_mid_record_returns_what_precedes_and_says_truncated(tmp_path):
    writer, _ = write_run(tmp_path, n=2000, chunk_size=4096)
    (path,) = writer.close()
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    recording = read_recording(cut)
    assert recording.truncated is not None and "ends inside the record" in recording.truncated
    seqs = [m.sequence for m in recording.messages if m.topic == POSE_KEY]
    assert 100 < len(seqs) < 2000 and seqs == list(range(len(seqs)))


def test_a_corrupted_chunk_is_a_clear_error_naming_file_and_offset_with_the_part_before_it(tmp_path):
    writer, _ = write_run(tmp_path, n=2000, chunk_size=4096)
    (path,) = writer.close()
    with open(path, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    target = chunks[len(chunks) // 2]
    data = bytearray(path.read_bytes())
    data[target.chunk_start_offset + target.chunk_length - 20] ^= 0xFF  # inside its compressed data
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(data)
    with pytest.raises(RecordingError, match=r"bad\.mcap: corrupted chunk at byte offset \d+") as exc:
        read_recording(bad)
    assert exc.value.offset == target.chunk_start_offset
    partial = exc.value.partial
    seqs = [m.sequence for m in partial.messages if m.topic == POSE_KEY]
    assert len(seqs) > 100 and seqs == list(range(len(seqs)))
    seen = []
    with pytest.raises(RecordingError):
        for message in iter_messages(bad):
            seen.append(message)
    assert len(seen) == len(partial.messages)


def test_not_an_mcap_file(tmp_path):
    (tmp_path / "x.mcap").write_bytes(b"hello, world")
    with pytest.raises(RecordingError, match="not an MCAP file"):
        read_recording(tmp_path / "x.mcap")
    with pytest.raises(RecordingError, match="cannot read"):
        read_recording(tmp_path / "missing.mcap")


def test_rotation_by_size_and_by_time_numbers_the_files_and_each_is_complete(tmp_path):
    writer, _ = write_run(tmp_path / "size", n=3000, chunk_size=4096, rotate_bytes=20_000)
    paths = writer.close()
    assert len(paths) >= 3 and [p.name for p in paths] == [f"rtest-{i}.mcap" for i in range(len(paths))]
    recordings = [read_recording(p) for p in paths]
    assert all(r.truncated is None and r.metadata == {"run": {"run_id": "rtest"}} for r in recordings)
    seqs = [m.sequence for r in recordings for m in r.messages if m.topic == POSE_KEY]
    assert seqs == list(range(3000))
    clock = FakeClock()
    writer = RecordingWriter(tmp_path / "time", run="rt", rotate_s=10.0, clock=clock)
    channel = writer.add_channel(untyped_channel("htmpc/@v1/mm1/x"))
    for i in range(30):
        clock.t = float(i)
        writer.write(channel, b"not json", log_time_ns=T0 + i, publish_time_ns=T0 + i)
    assert [len(read_recording(p).messages) for p in writer.close()] == [10, 10, 10]
    assert read_recording(tmp_path / "time" / "rt-0.mcap").channels["htmpc/@v1/mm1/x"].schema_name == ""


def test_a_recording_is_never_overwritten(tmp_path):
    RecordingWriter(tmp_path, run="same").close()
    with pytest.raises(RecordingError, match="exists already"):
        RecordingWriter(tmp_path, run="same")


def js_counts(path: Path) -> dict:
    if shutil.which("node") is None:
        pytest.skip("node is not installed (the second MCAP reader is the TypeScript library)")
    assert (JS_DIR / "node_modules" / "@mcap" / "core").is_dir(), f"run `npm ci --prefix {JS_DIR}` first"
    result = subprocess.run(["node", str(JS_DIR / "read.mjs"), str(path)], capture_output=True, text=True,
                            timeout=120, check=True)
    return json.loads(result.stdout)


def test_the_typescript_reader_reads_the_files_whole(tmp_path):
    writer, _ = write_run(tmp_path, n=3000, chunk_size=4096, rotate_bytes=40_000)
    for path in writer.close():
        js = js_counts(path)
        ours = read_recording(path)
        assert js["counts"] == ours.counts() and js["messages"] == len(ours.messages)
        assert js["metadata"] == ["run"]
        assert js["channels"][POSE_KEY] == {"message_encoding": "json", "schema": "BasePose",
                                            "schema_encoding": "jsonschema"}
