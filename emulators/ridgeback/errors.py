"""The error the Ridgeback (Puma CAN) emulator raises for an invalid setting or request."""

from __future__ import annotations

from stackbase.errors import StackError


class RidgebackEmulatorError(StackError, ValueError):
    """An invalid emulator setting (port, rate, timeout) or fault request (unknown wheel, bad fault code)."""
