"""The controller process, in one file per job.

- :mod:`htmpc.node.config`: :class:`HTMPCNodeConfig`, the node's settings.
- :mod:`htmpc.node.convert`: bus messages to the controller's types and back (pure).
- :mod:`htmpc.node.faults`: why the node commands zero.
- :mod:`htmpc.node.logic`: :class:`ControlLogic`, inputs in, commands and status out; no bus, no clock.
- :mod:`htmpc.node.control_thread`: the real-time engine (command loop, phase-locked control thread).
- :mod:`htmpc.node.lockstep_control`: the lockstep engine (one simulated instant per tick).
- :mod:`htmpc.node.process`: :class:`HTMPCNode`, the Zenoh shell, and ``main``.

Importing this package imports none of them: ``from htmpc.node import HTMPCNode`` loads the shell (and
Zenoh) on first use, so the logic modules can be imported without the bus.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_EXPORTS = {"HTMPCNodeConfig": "htmpc.node.config", "ControlLogic": "htmpc.node.logic",
            "HTMPCNode": "htmpc.node.process", "build_controller": "htmpc.node.process",
            "main": "htmpc.node.process"}


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'htmpc.node' has no attribute {name!r}; it exports {sorted(_EXPORTS)}")
