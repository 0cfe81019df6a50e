"""``python -m recordings.writer_bench [N]``: how fast the writer thread's work is on one core (header parse, write,
flush check) for N (100 000) ``BasePose`` payloads; prints messages/s and the file size."""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from htmpc_stack.messages import BasePose
from recordings.channels import payload_header, stack_channel
from recordings.writer import RecordingWriter


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    n = int(args[0]) if args else 100_000
    payloads = [BasePose(stamp_ns=10**18 + i, seq=i, x=0.001 * i, y=0.0, yaw=0.0).encode() for i in range(n)]
    with tempfile.TemporaryDirectory(prefix="htmpc-writer-bench-") as tmp:
        writer = RecordingWriter(tmp, run="bench")
        channel = writer.add_channel(stack_channel("htmpc/@v1/mm1/state/base/pose", "BasePose"))
        began = time.perf_counter()
        for i, payload in enumerate(payloads):
            header = payload_header(payload)
            writer.write(channel, payload, log_time_ns=10**18 + i, publish_time_ns=header.stamp_ns or 0,
                         sequence=header.seq or 0)
            writer.maybe_flush()
        (path,) = writer.close()
        elapsed = time.perf_counter() - began
        size = Path(path).stat().st_size
    print(f"{n / elapsed:.0f} messages/s ({n} x {len(payloads[0])} B payloads, {size / 1e6:.2f} MB zstd)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
