"""The error the UR controller emulator raises for an invalid setting or request."""

from __future__ import annotations

from stackbase.errors import StackError


class EmulatorError(StackError, ValueError):
    """An invalid emulator setting (port, rate, series) or a malformed request to the emulated controller."""
