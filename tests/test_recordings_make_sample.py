"""``make sample`` (recordings/make_sample.py): the demo's recording rewritten without the plant's truth, its
metadata kept and a ``sample`` record added (the demo run itself is the stack tests' business)."""

from __future__ import annotations

from recording_files import KEYS, T0, arm, mission_recording, write_recording

from recordings.make_sample import rewrite
from recordings.reader import read_recording


def test_the_sample_keeps_every_channel_but_the_plants_and_says_how_it_was_made(tmp_path):
    source = mission_recording(tmp_path / "run.mcap")
    with_plant = write_recording(tmp_path / "run-0.mcap", [
        (KEYS.plant_state_arm, arm(T0), T0), (KEYS.state_arm_joints, arm(T0 + 1), T0 + 1)])
    messages, channels = rewrite(with_plant, tmp_path / "out" / "sample.mcap", "a test")
    sample = read_recording(tmp_path / "out" / "sample.mcap")
    assert (messages, channels) == (1, 1) and list(sample.channels) == [KEYS.state_arm_joints]
    assert sample.metadata["sample"] == {"made_with": "a test", "source_file": "run-0.mcap",
                                         "left_out": "the channels whose key holds '/plant/'"}
    full = read_recording(source)
    rewrite(source, tmp_path / "copy.mcap", "a copy")
    copy = read_recording(tmp_path / "copy.mcap")
    assert copy.channels == full.channels and copy.truncated is None
    assert [(m.topic, m.data, m.log_time_ns, m.publish_time_ns, m.sequence) for m in copy.messages] == \
        [(m.topic, m.data, m.log_time_ns, m.publish_time_ns, m.sequence) for m in full.messages]
