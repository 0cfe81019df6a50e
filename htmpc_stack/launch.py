"""Entry point shared by every node process: ``python -m <module> --profile FILE [--name NAME]``."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable
from typing import Any

from htmpc_stack.profile import ProfileError, load_profile, node_config
from mm_description.errors import StackError

EXIT_CONFIG = 2
"""Exit status for a bad profile or configuration (the same settings will fail again)."""
EXIT_START = 3
"""Exit status for a start-up failure that is not a configuration error, e.g. a
:class:`~mm_description.errors.DeviceError` (a device that could not be reached or started)."""


def configure_logging(name: str, level: str) -> None:
    logging.basicConfig(level=getattr(logging, level.upper(), logging.INFO), stream=sys.stderr,
                        format=f"%(asctime)s {name} %(levelname)s %(name)s: %(message)s")


def node_main(
    description: str,
    default_name: str,
    config_cls: type,
    make_node: Callable[[Any], Any],
    argv: list[str] | None = None,
    probe: Callable[[Any], list[str]] | None = None,
    *,
    missing_ok: bool = False,
) -> int:
    """Parse the common options, load the node's typed configuration from the profile, run the node.

    With ``--check``, only load and check the configuration (and the files it names: the node config's
    ``preflight()``) and exit: the supervisor checks every process this way before it starts any.
    Exit status: 0 after a clean shutdown (or a passed check), 2 (:data:`EXIT_CONFIG`) for a bad profile
    or configuration (``<name>: configuration error: <msg>`` on stderr; a ``ValueError``, which includes
    :class:`~mm_description.errors.ConfigError`), 3 (:data:`EXIT_START`) when the node could not start for
    another diagnosed reason, any other :class:`~mm_description.errors.StackError` such as a
    :class:`~mm_description.errors.DeviceError` (``<name>: start-up failed: <msg>`` on stderr).

    With ``--probe`` (``htmpc-stack check``), call ``probe(config)``: it connects to the node's device, moves
    nothing and returns what it found, printed one line each on stdout (exit 0); a device that is missing
    raises a :class:`~mm_description.errors.StackError` (exit 3). A node without a device prints so (exit 0).

    ``missing_ok``: a process the profile does not declare runs with its configuration's defaults.
    """
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--profile", required=True, help="profile YAML file (e.g. profiles/sim.yaml)")
    parser.add_argument("--name", default=default_name, help=f"process name in the profile ({default_name})")
    parser.add_argument("--log-level", default="info", help="debug, info, warning or error (info)")
    parser.add_argument("--check", action="store_true", help="check the configuration and exit (0: valid)")
    parser.add_argument("--probe", action="store_true",
                        help="connect to the configured device, print what it found, move nothing (0: it answered)")
    args = parser.parse_args(argv)
    config: Any
    if args.probe:
        configure_logging(args.name, args.log_level)
        try:
            config = node_config(load_profile(args.profile), args.name, config_cls, missing_ok=missing_ok)
        except (ProfileError, ValueError) as exc:
            print(f"{args.name}: configuration error: {exc}", file=sys.stderr)
            return EXIT_CONFIG
        try:
            found = probe(config) if probe is not None else [f"{args.name}: no device to probe"]
        except (StackError, OSError) as exc:  # the device is missing, refused, or answered nonsense
            print(f"{args.name}: {exc}", file=sys.stderr)
            return EXIT_START
        for line in found:
            print(line)
        return 0
    if args.check:
        try:
            config = node_config(load_profile(args.profile), args.name, config_cls, missing_ok=missing_ok)
            preflight = getattr(config, "preflight", None)
            if preflight is not None:
                preflight()
        except (ProfileError, ValueError) as exc:
            print(f"{args.name}: configuration error: {exc}", file=sys.stderr)
            return EXIT_CONFIG
        return 0
    configure_logging(args.name, args.log_level)
    try:
        config = node_config(load_profile(args.profile), args.name, config_cls, missing_ok=missing_ok)
        node = make_node(config)
    except (ProfileError, ValueError) as exc:
        print(f"{args.name}: configuration error: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except StackError as exc:
        print(f"{args.name}: start-up failed: {exc}", file=sys.stderr)
        return EXIT_START
    node.run()
    return 0
