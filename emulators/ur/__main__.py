"""``python -m emulators.ur``: run the UR controller emulator until Ctrl-C or SIGTERM."""

from __future__ import annotations

import argparse

from emulators.service import emulator_main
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
    emulator_main(parser, argv, lambda args: UREmulator(EmulatorConfig(
        rtde_port=args.rtde_port, dashboard_port=args.dashboard_port, secondary_port=args.secondary_port,
        series=args.series, rate_hz=args.rate_hz)))


if __name__ == "__main__":
    main()
