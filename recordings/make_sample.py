"""Make the shipped sample recording, ``recordings/samples/delivery-sim.mcap`` (``make sample``).

``python -m recordings.make_sample [--out FILE] [--profile sim]``: runs ``htmpc-stack demo`` (the delivery
mission, six tasks, in simulation in real time) on the profile moved onto a free loopback port, with today's
recorder into a temporary folder, then rewrites its recording without the simulated plant's own ``plant/*``
truth (what a robot does not have, and half the file) and with a ``sample`` metadata record saying how it was
made. The run is in real time, so a replay in Foxglove plays at the robot's pace; it is not bit-identical from
one run to the next (``lockstep`` would be, in simulated time).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from htmpc_stack.bench import free_port
from htmpc_stack.profile import derive_profile
from htmpc_stack.profile_recorder import RECORD_DIR_ENV
from htmpc_stack.zconfig import loopback_endpoint
from recordings.channels import ChannelSpec
from recordings.reader import read_recording
from recordings.writer import RecordingWriter

DEFAULT_OUT = Path("recordings/samples/delivery-sim.mcap")
"""Relative to the checkout (where ``make sample`` runs)."""
LEFT_OUT = "/plant/"
"""Channels whose key holds this are left out: the plant's truth (``<root>/plant/state/...``)."""


def record_demo(profile: str, work: Path, timeout_s: float) -> Path:
    """Run the demo on ``profile`` (on a free port) with the recorder into ``work``; its one recording."""
    derived = derive_profile(profile, work / "profile.yaml", router=loopback_endpoint(free_port()))
    env = {**os.environ, RECORD_DIR_ENV: str(work / "recording")}
    done = subprocess.run([sys.executable, "-m", "stack_cli", "demo", "--profile", str(derived.path),
                           "--log-dir", str(work / "logs")], env=env, timeout=timeout_s, check=False)
    if done.returncode != 0:
        raise SystemExit(f"make_sample: the demo failed (exit {done.returncode}; logs in {work / 'logs'})")
    (recording,) = sorted((work / "recording").glob("*.mcap"))
    return recording


def rewrite(source: Path, out: Path, made_with: str) -> tuple[int, int]:
    """Write ``source`` into ``out`` without the :data:`LEFT_OUT` channels, its metadata kept and a ``sample``
    record added; (messages, channels) written."""
    recording = read_recording(source)
    metadata = {**recording.metadata, "sample": {"made_with": made_with, "source_file": source.name,
                                                  "left_out": f"the channels whose key holds {LEFT_OUT!r}"}}
    kept = {topic: info for topic, info in recording.channels.items() if LEFT_OUT not in topic}
    with tempfile.TemporaryDirectory() as tmp:
        writer = RecordingWriter(tmp, run="sample", metadata=metadata)
        ids = {topic: writer.add_channel(ChannelSpec(topic, info.schema_name, info.schema_encoding, info.schema,
                                                     info.message_encoding)) for topic, info in kept.items()}
        for m in recording.messages:
            if m.topic in ids:
                writer.write(ids[m.topic], m.data, log_time_ns=m.log_time_ns, publish_time_ns=m.publish_time_ns,
                             sequence=m.sequence)
        (written,) = writer.close()
        out.parent.mkdir(parents=True, exist_ok=True)
        written.replace(out)
        return writer.messages, len(ids)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m recordings.make_sample", description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the sample file (recordings/samples/...)")
    parser.add_argument("--profile", default="sim", help="the profile of the run (sim: real time)")
    parser.add_argument("--timeout", type=float, default=900.0, help="limit of the demo run [s] (900)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="htmpc-sample-") as tmp:
        source = record_demo(args.profile, Path(tmp), args.timeout)
        made_with = (f"python -m recordings.make_sample (make sample): htmpc-stack demo --profile {args.profile} "
                     f"on a free port, then the {LEFT_OUT}* channels left out")
        messages, channels = rewrite(source, args.out, made_with)
    print(f"{args.out}: {messages} messages on {channels} channels, {args.out.stat().st_size / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
