"""``python -m emulators.mocap``: a stand-alone NatNet server on 127.0.0.1 until Ctrl-C or SIGTERM.

It serves a trajectory file (``--trajectory FILE``, CSV or YAML, see
:class:`~emulators.mocap.plant_source.TrajectoryBodySource`) or, without one, a fixed scene: the body
``base`` at (0, 0, 0) and ``person`` at (2, 1, 1.7), both level.
"""

from __future__ import annotations

import argparse

from emulators.mocap.natnet_server import NatNetServer
from emulators.mocap.plant_source import TrajectoryBodySource
from emulators.mocap.source import BodySource, RigidBodySample, StaticBodySource
from emulators.service import emulator_main

FIXED_SCENE = (RigidBodySample("base", 1, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
               RigidBodySample("person", 2, (2.0, 1.0, 1.7), (0.0, 0.0, 0.0, 1.0)))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Emulated OptiTrack Motive NatNet server (unicast, 127.0.0.1)")
    parser.add_argument("--trajectory", help="CSV or YAML rows t,name,x,y,z,qx,qy,qz,qw (default: a fixed scene)")
    parser.add_argument("--loop", action="store_true", help="restart the trajectory after its last time")
    parser.add_argument("--command-port", type=int, default=1510)
    parser.add_argument("--data-port", type=int, default=1511)
    parser.add_argument("--rate-hz", type=float, default=120.0)
    parser.add_argument("--latency-s", type=float, default=0.0)
    parser.add_argument("--dropout", type=float, default=0.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--up-axis", choices=("y", "z"), default="y")
    parser.add_argument("--natnet-version", default="4.1")
    emulator_main(parser, argv, _server)


def _server(args: argparse.Namespace) -> NatNetServer:
    source: BodySource = (TrajectoryBodySource(args.trajectory, loop=args.loop) if args.trajectory
                          else StaticBodySource(FIXED_SCENE))
    return NatNetServer(source, command_port=args.command_port, data_port=args.data_port, rate_hz=args.rate_hz,
                        latency_s=args.latency_s, dropout=args.dropout, seed=args.seed, up_axis=args.up_axis,
                        version=args.natnet_version)


if __name__ == "__main__":
    main()
