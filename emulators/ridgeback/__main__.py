"""``python -m emulators.ridgeback``: the four Puma drivers on first-order wheels, until Ctrl-C, SIGTERM or EOF.

Prints one line per server once it listens (``slcan socket://127.0.0.1:PORT``, ``socketcand 127.0.0.1 PORT``)
and ``ready``. Faults at start from the options (``--silence FL``, ``--fault FR=0x04``, ``--bus-off``); at run
time one control per line on stdin (``silence FL``, ``answer FL``, ``fault FL 4``, ``power-reset FL``,
``bus-off``, ``bus-on``, ``drop 0.1``, ``clear``), each answered ``ok: ...`` or ``error: ...`` on stdout. With stdin
at end of file (``< /dev/null``) the emulator keeps running (``--exit-on-eof`` stops it). ``--feedback polled`` makes
the firmware answer requests only (default ``streamed``).
"""

from __future__ import annotations

import argparse
import sys
import threading

from emulators.ridgeback.config import (
    DEFAULT_RATE_HZ,
    DEFAULT_STATUS_STREAM_RATE_HZ,
    DEFAULT_STREAM_RATE_HZ,
    FIRMWARE_FEEDBACK,
    RidgebackEmulatorConfig,
)
from emulators.ridgeback.emulator import RidgebackEmulator
from emulators.ridgeback.puma_device import DEFAULT_SETPOINT_TIMEOUT_S
from emulators.service import emulator_main


def _port(text: str) -> int | None:
    return None if text.lower() in ("off", "none") else int(text)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="Emulated Ridgeback Puma motor drivers (FL 5, FR 4, RL 2, RR 3) on a CAN bus served on 127.0.0.1")
    parser.add_argument("--slcan-port", type=_port, default=29537, help="SLCAN over TCP (0: a free port, off: none)")
    parser.add_argument("--socketcand-port", type=_port, default=None,
                        help="socketcand raw mode (0: a free port; default off)")
    parser.add_argument("--can-channel", default="can0", help="the channel a socketcand client opens")
    parser.add_argument("--rate-hz", type=float, default=DEFAULT_RATE_HZ, help="control tick")
    parser.add_argument("--setpoint-timeout-s", type=float, default=DEFAULT_SETPOINT_TIMEOUT_S)
    parser.add_argument("--tau-s", type=float, default=0.05, help="first-order wheel lag")
    parser.add_argument("--feedback", choices=FIRMWARE_FEEDBACK, default="streamed",
                        help="the firmware: stream speed, position, current and fault unrequested, or only answer")
    parser.add_argument("--stream-rate-hz", type=float, default=DEFAULT_STREAM_RATE_HZ)
    parser.add_argument("--status-stream-rate-hz", type=float, default=DEFAULT_STATUS_STREAM_RATE_HZ)
    parser.add_argument("--silence", action="append", default=[], metavar="WHEEL", help="a silent driver (repeatable)")
    parser.add_argument("--fault", action="append", default=[], metavar="WHEEL=CODE",
                        help="a driver reporting fault CODE, its motor stopped (repeatable)")
    parser.add_argument("--bus-off", action="store_true", help="start with the bus off")
    parser.add_argument("--exit-on-eof", action="store_true", help="stop when stdin ends")
    emulator_main(parser, argv, _emulator, _ready)


def _emulator(args: argparse.Namespace) -> RidgebackEmulator:
    config = RidgebackEmulatorConfig(slcan_port=args.slcan_port, socketcand_port=args.socketcand_port,
                                     can_channel=args.can_channel, rate_hz=args.rate_hz,
                                     setpoint_timeout_s=args.setpoint_timeout_s, tau_s=args.tau_s,
                                     feedback=args.feedback, stream_rate_hz=args.stream_rate_hz,
                                     status_stream_rate_hz=args.status_stream_rate_hz)
    emulator = RidgebackEmulator(config)
    for wheel in args.silence:
        emulator.silence(wheel)
    for item in args.fault:
        wheel, _, code = item.partition("=")
        emulator.fault(wheel, int(code, 0))
    return emulator


def _ready(args: argparse.Namespace, emulator: RidgebackEmulator, stop: threading.Event) -> None:
    """Faults at start, the servers' lines and ``ready`` on stdout, then the controls read from stdin."""
    if args.bus_off:
        emulator.bus_off(True)
    if emulator.slcan is not None:
        print(f"slcan {emulator.slcan_channel}", flush=True)
    if emulator.socketcand is not None:
        print(f"socketcand 127.0.0.1 {emulator.socketcand_port}", flush=True)
    print("ready", flush=True)

    def controls() -> None:
        for line in sys.stdin:
            if line.strip():
                print(emulator.apply_control(line), flush=True)
        if args.exit_on_eof:
            stop.set()

    threading.Thread(target=controls, name="ridgeback-emulator-controls", daemon=True).start()


if __name__ == "__main__":
    main()
