"""``python -m emulators.ur``: run the UR controller emulator until Ctrl-C or SIGTERM."""

from __future__ import annotations

import argparse
import logging
import signal
import threading

from emulators.ur.config import SERIES, EmulatorConfig
from emulators.ur.emulator import UREmulator


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="Emulated UR controller: RTDE, Dashboard and secondary (URScript) servers on 127.0.0.1")
    parser.add_argument("--rtde-port", type=int, default=30004)
    parser.add_argument("--dashboard-port", type=int, default=29999)
    parser.add_argument("--secondary-port", type=int, default=30002, help="URScript in (the secondary interface)")
    parser.add_argument("--series", choices=SERIES, default="cb3")
    parser.add_argument("--rate-hz", type=float, default=None, help="control and RTDE rate (default: the series')")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    config = EmulatorConfig(rtde_port=args.rtde_port, dashboard_port=args.dashboard_port,
                            secondary_port=args.secondary_port, series=args.series,
                            rate_hz=args.rate_hz)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with UREmulator(config).start():
        try:
            stop.wait()
        except KeyboardInterrupt:
            pass


if __name__ == "__main__":
    main()
