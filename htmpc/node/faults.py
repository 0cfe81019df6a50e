"""Fault tracking of the controller node: why it commands zero, by cause; each change logged once."""

from __future__ import annotations

import logging


class Faults:
    """Active faults by cause (``state``, ``input``, ``plan``); not thread-safe (the caller serialises)."""

    def __init__(self, log: logging.Logger) -> None:
        self._log = log
        self._active: dict[str, str] = {}

    def set(self, cause: str, detail: str | None, level: int = logging.WARNING) -> None:
        """Raise (``detail`` given, logged at ``level`` if new) or clear (None) the fault of ``cause``."""
        if detail is None:
            if self._active.pop(cause, None) is not None:
                self._log.info("%s fault cleared", cause)
            return
        if cause not in self._active:
            self._log.log(level, "%s fault: %s; commanding zero", cause, detail)
        self._active[cause] = detail

    @property
    def current(self) -> str | None:
        """The first active fault, as ``cause: detail``, or None."""
        return next((f"{cause}: {detail}" for cause, detail in self._active.items()), None)
