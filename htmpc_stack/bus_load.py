"""The Ridgeback part of ``htmpc-stack bench-driver``: the frames the ``can`` backend puts on the Puma bus, its load.

For each firmware of the Ridgeback emulator (``streamed``: the speed, position, current and fault status come
unrequested, as Clearpath's driver expects; ``polled``: they are only answered), the bench starts
the ``hil-base`` profile's router, simplant, ``ridgeback_emulator`` and ``ridgeback`` (``backend: can`` on
``slcan_tcp``, ``feedback: auto``) on free ports, plays the controller (``cmd/base/twist`` every 20 ms, forward
0.2 m/s and back), and joins the emulated bus as one more SLCAN client (:class:`BusSniffer`: it sees every other
client's frames and every frame of the emulated drivers). Over the window it counts, per second (:func:`tally`):

* the host's frames: set-points (``SpeedSet`` with data), requests (a value id without data), other writes;
* the drivers' frames: those answering a request of the same id (*solicited*) and the others (*streamed*);

and the bus load (:func:`frame_bits`): a classic data frame with a 29-bit id and ``n`` data bytes is
1 SOF + 11 id + SRR + IDE + 18 id + RTR + 2 reserved + 4 DLC + 8n data + 15 CRC + CRC delimiter + 2 ACK + 7 EOF
+ 3 interframe = 67 + 8n bits; with the worst-case bit stuffing (one stuff bit per 4 of the 54 + 8n bits from the
SOF to the CRC) 67 + 8n + floor((53 + 8n) / 4) bits (Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN)
schedulability analysis: refuted, revisited and revised", Real-Time Systems 35, 2007, eq. 3 with g = 54 for
extended frames). Load = bits per second / 1 Mbit/s.

Clearpath's own rate, from its sources (:data:`CLEARPATH_FRAMES_PER_CYCLE`): ``ridgeback_base.cpp:111`` runs the
control thread at 25 Hz; each cycle ``command()`` sends one ``SpeedSet`` (4 bytes) per driver
(``ridgeback_hardware.cpp:219-227``, ``puma_motor_driver`` ``driver.cpp:199-203``) and ``requestData()`` one power
flag request (no data) per driver (``ridgeback_hardware.cpp:129-135``, ``driver.cpp:562-565``), which each driver
answers (1 byte): 4 x (4 + 0 + 1-byte reply) = 12 frames a cycle, 300 frames/s, 24 100 bit/s (2.4 % of 1 Mbit/s)
without stuffing. Whatever the firmware streams comes on top of that under either host (it is the firmware's, and
its rate is not documented), so the target (at most Clearpath's rate plus 10 %) is checked on the host's traffic:
its frames and the replies they solicit.
"""

from __future__ import annotations

import socket
import tempfile
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from htmpc_stack.bench import _progress, free_port
from htmpc_stack.keys import Keys
from htmpc_stack.messages import BaseTwistCommand
from htmpc_stack.profile import Profile, derive_profile, load_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.supervisor import Supervisor
from htmpc_stack.zconfig import loopback_endpoint
from protocols.can_frame import CanFrame
from protocols.puma import ids
from protocols.slcan.codec import SlcanDecoder, StampedFrame, encode_command

PROFILE: Final = packaged_profile("hil-base")
KEEP: Final = ("router", "simplant", "ridgeback_emulator", "ridgeback")
FIRMWARES: Final = ("streamed", "polled")
BITRATE: Final = 1_000_000
CLEARPATH_CYCLE_HZ: Final = 25.0
"""ridgeback_base.cpp:111, CONTROL_THREAD_RATE."""
CLEARPATH_FRAMES_PER_CYCLE: Final = ((4, 4), (4, 0), (4, 1))
"""(frames, data bytes) each cycle: four SpeedSet, four power requests, four power replies."""
TARGET_SHARE: Final = 1.10
"""The target: the host's traffic at most Clearpath's plus 10 %."""
COMMAND_PERIOD_S: Final = 0.02
SPEED_M_S: Final = 0.2
HOLD_S: Final = 2.0
READY_TIMEOUT_S: Final = 60.0


def frame_bits(data_bytes: int, *, stuffing: bool = False) -> int:
    """Bits on the wire of a classic data frame with a 29-bit id and ``data_bytes`` bytes, interframe space included
    (without stuffing, or with the worst case; see the module docstring)."""
    if not 0 <= data_bytes <= 8:
        raise ValueError(f"a classic CAN frame carries 0..8 bytes, got {data_bytes}")
    bits = 67 + 8 * data_bytes
    return bits + (53 + 8 * data_bytes) // 4 if stuffing else bits


def clearpath_rate() -> dict[str, float]:
    """Clearpath's own Ridgeback driver on the bus: frames/s, bit/s and load (without and with worst stuffing)."""
    frames = sum(n for n, _ in CLEARPATH_FRAMES_PER_CYCLE) * CLEARPATH_CYCLE_HZ
    bits = sum(n * frame_bits(b) for n, b in CLEARPATH_FRAMES_PER_CYCLE) * CLEARPATH_CYCLE_HZ
    worst = sum(n * frame_bits(b, stuffing=True) for n, b in CLEARPATH_FRAMES_PER_CYCLE) * CLEARPATH_CYCLE_HZ
    return {"frames_per_s": frames, "bits_per_s": bits, "load_percent": 100.0 * bits / BITRATE,
            "load_percent_worst_stuffing": 100.0 * worst / BITRATE}


@dataclass(frozen=True)
class SeenFrame:
    """A frame the sniffer saw: when (local monotonic [s]), its id and data."""

    t_s: float
    arbitration_id: int
    data: bytes


KINDS: Final = ("setpoints", "requests", "host_writes", "solicited", "streamed", "other")


def kind_of(frame: SeenFrame, pending: dict[int, int]) -> str:
    """Who sent ``frame`` and why (see the module docstring); ``pending`` counts requests not yet answered by id."""
    fields = ids.parse_id(frame.arbitration_id)
    if fields.device_type != ids.DeviceType.MOTOR or fields.manufacturer != ids.Manufacturer.LUMINARY_MICRO:
        return "other"
    api = fields.api
    if not frame.data:
        if api in ids.DATALESS_COMMANDS:
            return "host_writes"
        pending[frame.arbitration_id] = pending.get(frame.arbitration_id, 0) + 1
        return "requests"
    if api == ids.SPEED_SET:
        return "setpoints"
    if fields.api_class != ids.ApiClass.STATUS:  # configuration writes (references, lines, gains)
        return "solicited" if pending.pop(frame.arbitration_id, 0) else "host_writes"
    if pending.get(frame.arbitration_id, 0):
        pending[frame.arbitration_id] -= 1
        return "solicited"
    return "streamed"


def tally(frames: Iterable[SeenFrame], window_s: float) -> dict[str, Any]:
    """Frames/s by kind, the host's traffic (its frames and the replies it solicits) and the bus load."""
    if not window_s > 0:
        raise ValueError(f"window_s must be > 0, got {window_s}")
    counts = dict.fromkeys(KINDS, 0)
    bits = worst = 0
    host_bits = 0
    pending: dict[int, int] = {}
    for frame in frames:
        kind = kind_of(frame, pending)
        counts[kind] += 1
        b = frame_bits(len(frame.data))
        bits += b
        worst += frame_bits(len(frame.data), stuffing=True)
        if kind in ("setpoints", "requests", "host_writes", "solicited"):
            host_bits += b
    per_s = {k: v / window_s for k, v in counts.items()}
    host = sum(per_s[k] for k in ("setpoints", "requests", "host_writes", "solicited"))
    clearpath = clearpath_rate()
    return {
        "window_s": window_s,
        "frames_per_s": per_s,
        "total_frames_per_s": sum(per_s.values()),
        "host_frames_per_s": host,
        "host_load_percent": 100.0 * host_bits / window_s / BITRATE,
        "load_percent": 100.0 * bits / window_s / BITRATE,
        "load_percent_worst_stuffing": 100.0 * worst / window_s / BITRATE,
        "host_share_of_clearpath": host / clearpath["frames_per_s"],
        "within_target": host <= TARGET_SHARE * clearpath["frames_per_s"],
    }


class BusSniffer:
    """One more SLCAN client of the emulated bus (``127.0.0.1:port``): records every frame it sees while recording."""

    def __init__(self, port: int) -> None:
        self._socket = socket.create_connection(("127.0.0.1", port), timeout=10.0)
        for code, argument in (("C", ""), ("S", "8"), ("O", "")):
            self._socket.sendall(encode_command(code, argument))
        self._socket.settimeout(0.1)
        self._decoder = SlcanDecoder()
        self._lock = threading.Lock()
        self._frames: list[SeenFrame] = []
        self._recording = False
        self._stop = threading.Event()
        self.seen = threading.Event()
        """Set by the first frame."""
        self._thread = threading.Thread(target=self._run, name="bench-bus-sniffer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                chunk = self._socket.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            if not chunk:
                return
            now = time.monotonic()
            for item in self._decoder.feed(chunk.replace(b"\a", b"")):
                frame = item.frame if isinstance(item, StampedFrame) else item
                if isinstance(frame, CanFrame) and frame.is_extended and not frame.is_remote:
                    self.seen.set()
                    with self._lock:
                        if self._recording:
                            self._frames.append(SeenFrame(now, frame.arbitration_id, frame.data))

    def record(self, on: bool) -> None:
        with self._lock:
            self._recording = on

    def frames(self) -> list[SeenFrame]:
        with self._lock:
            return list(self._frames)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._socket.close()


def bench_profile(firmware: str, target: Path) -> Profile:
    """hil-base.yaml on a free router port and SLCAN port, only the base's processes, the emulator's firmware set."""
    port = free_port()
    names = load_profile(PROFILE).processes
    return derive_profile(PROFILE, target, router=loopback_endpoint(free_port()),
                          settings={"ridgeback_emulator": {"slcan_port": port, "feedback": firmware},
                                    "ridgeback": {"can": {"channel": f"socket://127.0.0.1:{port}"}}},
                          drop=tuple(n for n in names if n not in KEEP))


def run_firmware(firmware: str, duration_s: float, log_dir: Path, startup_timeout_s: float,
                 stop: threading.Event) -> dict[str, Any]:
    """One firmware: start the base's stack, command it, count the bus's frames for ``duration_s`` [s], stop."""
    with tempfile.TemporaryDirectory(prefix="htmpc-bench-bus-") as tmp:
        profile = bench_profile(firmware, Path(tmp) / f"bench-bus-{firmware}.yaml")
        port = int(profile.process("ridgeback_emulator").settings["slcan_port"])
        supervisor = Supervisor(profile, log_dir / f"ridgeback-{firmware}", startup_timeout_s=startup_timeout_s)
        _progress(f"ridgeback ({firmware} firmware): starting {', '.join(n for g in profile.groups for n in g)} "
                  f"on {profile.router}")
        supervisor.start()
        publisher = supervisor.session.declare_publisher(Keys(profile.robot).cmd_base_twist, express=True)  # type: ignore[call-arg]
        sniffer = BusSniffer(port)
        try:
            if not supervisor.run_until(lambda: sniffer.seen.is_set() or stop.is_set(), timeout_s=READY_TIMEOUT_S):
                raise RuntimeError(f"ridgeback: nothing on the bus within {READY_TIMEOUT_S:g} s: "
                                   f"{supervisor.failure or supervisor.reports}")
            seq = 0
            started = time.monotonic()
            measuring_from = started + 2.0  # the configuration is done and the stream settled
            sniffer_started = False
            while time.monotonic() < measuring_from + duration_s and not stop.is_set():
                now = time.monotonic()
                if not sniffer_started and now >= measuring_from:
                    sniffer.record(True)
                    sniffer_started = True
                phase = int((now - started) / HOLD_S) % 2
                publisher.put(BaseTwistCommand(stamp_ns=time.time_ns(), seq=seq, vx=SPEED_M_S * (1 - 2 * phase),
                                               vy=0.0, wz=0.0).encode())
                seq += 1
                supervisor.poll()
                if supervisor.failure is not None:
                    raise RuntimeError(f"ridgeback: the stack failed during the bench: {supervisor.failure}")
                time.sleep(COMMAND_PERIOD_S)
            sniffer.record(False)
            window_s = max(1e-3, time.monotonic() - measuring_from)
        finally:
            sniffer.close()
            publisher.undeclare()
            supervisor.stop()
    result = tally(sniffer.frames(), window_s)
    result.update(firmware=firmware, supervisor_reports=supervisor.reports)
    return result


def run_bus_bench(duration_s: float, log_dir: Path, startup_timeout_s: float, stop: threading.Event,
                  firmwares: Sequence[str] = FIRMWARES) -> dict[str, Any]:
    """Each firmware in turn; with Clearpath's own rate and the target."""
    out: dict[str, Any] = {"clearpath": clearpath_rate(), "target_share": TARGET_SHARE, "firmwares": {}}
    for firmware in firmwares:
        if stop.is_set():
            break
        out["firmwares"][firmware] = run_firmware(firmware, duration_s, log_dir, startup_timeout_s, stop)
    return out


def format_bus_report(result: dict[str, Any]) -> list[str]:
    """The Ridgeback lines of the bench's report."""
    cp = result["clearpath"]
    lines = [f"Ridgeback CAN bus (1 Mbit/s; a 29-bit data frame of n bytes is 67 + 8n bits, 67 + 8n + "
             f"floor((53 + 8n)/4) with worst stuffing): Clearpath's driver {cp['frames_per_s']:.0f} frames/s "
             f"({cp['load_percent']:.2f} %; 25 Hz x 4 SpeedSet + 4 power requests + 4 replies), target <= "
             f"{100 * result['target_share']:.0f} % of it for the host's traffic"]
    for firmware, r in result["firmwares"].items():
        f = r["frames_per_s"]
        lines.append(f"  {firmware} firmware: host {r['host_frames_per_s']:.0f} frames/s "
                     f"({100 * r['host_share_of_clearpath']:.0f} % of Clearpath's, "
                     f"{'within' if r['within_target'] else 'beyond'} the target; set-points {f['setpoints']:.0f}, "
                     f"requests {f['requests']:.0f}, solicited replies {f['solicited']:.0f}), streamed "
                     f"{f['streamed']:.0f}, total {r['total_frames_per_s']:.0f} frames/s, load "
                     f"{r['load_percent']:.2f} % ({r['load_percent_worst_stuffing']:.2f} % worst stuffing), over "
                     f"{r['window_s']:.0f} s")
        lines.extend(f"  {firmware} supervisor: {line}" for line in r["supervisor_reports"])
    return lines
