"""A test helper process: a TCP relay that delays everything it forwards, and stalls now and then.

    python tests/delay_relay.py --listen 127.0.0.1:7450 --target 10.21.0.1:7447 --delay-ms 50 \\
        [--stall-ms 150 --stall-every-s 5]

These kernels have no ``tc netem``; a machine's router pointed at this relay (``connect: [{host: robot, via:
tcp/127.0.0.1:7450}]``) sees its link to the other machine with ``--delay-ms`` added in each direction (one way:
the round trip gains twice that), and every ``--stall-every-s`` a stall of ``--stall-ms`` during which nothing is
delivered (what arrived meanwhile is delivered after it, in order): a congested or flapping link. Bytes are
forwarded unchanged (TLS passes through). Prints ``listening`` once it listens; on SIGINT or SIGTERM prints a JSON
line of what it did (connections, bytes each way, stalls) and exits.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys
import time
from collections import deque
from dataclasses import dataclass, field


@dataclass
class Schedule:
    """Added delay [s] per chunk, and stall windows ``[k * every + offset, ... + stall)`` from ``t0``."""

    delay_s: float
    stall_s: float = 0.0
    every_s: float = 0.0
    t0: float = field(default_factory=time.monotonic)
    stalls_seen: set[int] = field(default_factory=set)

    def release_at(self, arrival: float) -> float:
        """When a chunk that arrived at ``arrival`` may leave: after the delay, and after any stall then under way."""
        due = arrival + self.delay_s
        if self.stall_s <= 0.0 or self.every_s <= 0.0:
            return due
        k, phase = divmod(due - self.t0, self.every_s)
        start = self.every_s - self.stall_s  # each period ends with its stall
        if phase >= start:
            self.stalls_seen.add(int(k))
            return self.t0 + (k + 1) * self.every_s
        return due


@dataclass
class Counters:
    connections: int = 0
    bytes_out: int = 0
    bytes_back: int = 0


async def _pump(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, schedule: Schedule, counters: Counters,
                attribute: str) -> None:
    """Forward ``reader`` to ``writer``, each chunk released at its :meth:`Schedule.release_at`."""
    pending: deque[tuple[float, bytes]] = deque()
    arrived = asyncio.Event()
    closed = False

    async def read() -> None:
        nonlocal closed
        try:
            while chunk := await reader.read(65536):
                pending.append((schedule.release_at(time.monotonic()), chunk))
                arrived.set()
        except (ConnectionError, OSError):
            pass
        closed = True
        arrived.set()

    reading = asyncio.create_task(read())
    try:
        while True:
            if not pending:
                if closed:
                    break
                arrived.clear()
                await arrived.wait()
                continue
            release, chunk = pending[0]
            wait = release - time.monotonic()
            if wait > 0:
                await asyncio.sleep(wait)
            pending.popleft()
            writer.write(chunk)
            await writer.drain()
            setattr(counters, attribute, getattr(counters, attribute) + len(chunk))
    except (ConnectionError, OSError):
        pass
    finally:
        reading.cancel()
        writer.close()


async def _serve(listen: tuple[str, int], target: tuple[str, int], schedule: Schedule, stop: asyncio.Event,
                 counters: Counters) -> None:
    async def handle(client_reader: asyncio.StreamReader, client_writer: asyncio.StreamWriter) -> None:
        try:
            server_reader, server_writer = await asyncio.open_connection(*target)
        except OSError:
            client_writer.close()
            return
        counters.connections += 1
        await asyncio.gather(_pump(client_reader, server_writer, schedule, counters, "bytes_out"),
                             _pump(server_reader, client_writer, schedule, counters, "bytes_back"))

    server = await asyncio.start_server(handle, *listen, reuse_address=True)
    print("listening", flush=True)
    async with server:
        await stop.wait()


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host, int(port)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--listen", type=_address, required=True, help="HOST:PORT to listen on")
    parser.add_argument("--target", type=_address, required=True, help="HOST:PORT to forward to")
    parser.add_argument("--delay-ms", type=float, default=50.0, help="added one-way delay [ms] (50)")
    parser.add_argument("--stall-ms", type=float, default=0.0, help="length of each stall [ms] (0: none)")
    parser.add_argument("--stall-every-s", type=float, default=0.0, help="one stall per this period [s]")
    args = parser.parse_args(argv)
    schedule = Schedule(args.delay_ms / 1e3, args.stall_ms / 1e3, args.stall_every_s)
    counters = Counters()

    async def run() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for signum in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(signum, stop.set)
        with contextlib.suppress(asyncio.CancelledError):
            await _serve(args.listen, args.target, schedule, stop, counters)

    asyncio.run(run())
    print(json.dumps({"connections": counters.connections, "bytes_out": counters.bytes_out,
                      "bytes_back": counters.bytes_back, "stalls": len(schedule.stalls_seen),
                      "delay_ms": args.delay_ms, "stall_ms": args.stall_ms}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
