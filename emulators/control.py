"""Fault injection into a running emulator process: commands in words on ``emulator/<name>/control``.

``htmpc-stack inject --profile P NAME COMMAND...`` (or a test) publishes an :class:`EmulatorControl`; the
emulator node queues it on Zenoh's thread and applies it on its own loop thread, between two control ticks,
with its emulator's ``apply_control(line) -> str`` (which says what it did, or ``error: ...``).
"""

from __future__ import annotations

import queue
from collections.abc import Callable

from htmpc_stack.messages import EmulatorControl
from htmpc_stack.node import Node


class ControlQueue:
    """The control commands sent to emulator node ``node`` (its name), applied by :meth:`apply_pending`."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._pending: queue.SimpleQueue[str] = queue.SimpleQueue()
        node.subscribe(node.keys.emulator_control(node.config.name), EmulatorControl,
                       lambda message: self._pending.put(message.command))

    def apply_pending(self, apply: Callable[[str], str]) -> None:
        """Apply every queued command (loop thread); each one and its outcome is logged."""
        while True:
            try:
                command = self._pending.get_nowait()
            except queue.Empty:
                return
            try:
                outcome = apply(command)
            except Exception as error:  # a bad command never stops the emulator
                outcome = f"error: {error}"
            self._node.log.warning("control %r: %s", command, outcome)
