"""Entry point shared by every node process: ``python -m <module> --profile FILE [--name NAME]``."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable
from typing import Any

from htmpc_stack.profile import load_profile, node_config
from stackbase.errors import ConfigError, DeviceError, StackError, exit_of

EXIT_CONFIG = ConfigError.exit_status
"""Exit status for a bad profile or configuration (the same settings will fail again)."""
EXIT_DEVICE = DeviceError.exit_status
"""Exit status for a device that could not be reached or started (:class:`~stackbase.errors.DeviceError`)."""
EXIT_START = StackError.exit_status
"""Exit status for any other diagnosed start-up failure (e.g. a MuJoCo scene that does not compile); the
other kinds' statuses are in :mod:`stackbase.errors`."""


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
    Exit status: 0 after a clean shutdown (or a passed check); a process that cannot start exits with the
    status of its failure's kind and says ``<name>: <label>: <msg>`` on stderr (:func:`stackbase.errors.exit_of`):
    2 (:data:`EXIT_CONFIG`) ``configuration error``, 3 (:data:`EXIT_DEVICE`) ``device unreachable``,
    4 (:data:`EXIT_START`) ``start-up failed``, 5 ``robot description missing``, 6 ``bad input``.

    With ``--probe`` (``htmpc-stack check``), call ``probe(config)``: it connects to the node's device, moves
    nothing and returns what it found, printed one line each on stdout (exit 0); a device that is missing
    raises a :class:`~stackbase.errors.DeviceError` (exit 3). A node without a device prints so (exit 0).

    ``missing_ok``: a process the profile does not declare runs with its configuration's defaults.
    """
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--profile", required=True,
                        help="a packaged profile by name (sim, lockstep, hil, ...) or a profile YAML file")
    parser.add_argument("--name", default=default_name, help=f"process name in the profile ({default_name})")
    parser.add_argument("--log-level", default="info", help="debug, info, warning or error (info)")
    parser.add_argument("--check", action="store_true", help="check the configuration and exit (0: valid)")
    parser.add_argument("--probe", action="store_true",
                        help="connect to the configured device, print what it found, move nothing (0: it answered)")
    args = parser.parse_args(argv)
    config: Any
    if args.probe or not args.check:
        configure_logging(args.name, args.log_level)
    try:
        config = node_config(load_profile(args.profile), args.name, config_cls, missing_ok=missing_ok)
        if args.probe:
            found = probe(config) if probe is not None else [f"{args.name}: no device to probe"]
            print("\n".join(found))
            return 0
        if args.check:
            preflight = getattr(config, "preflight", None)
            if preflight is not None:
                preflight()
            return 0
        node = make_node(config)
    except (StackError, OSError, ValueError) as exc:  # diagnosed; a bug keeps its traceback
        status, label = exit_of(exc)
        print(f"{args.name}: {label}: {exc}", file=sys.stderr)
        return status
    node.run()
    return 0
