"""The error an RTDE byte stream or packet raises when it does not follow the specification."""

from __future__ import annotations

from stackbase.errors import InputError


class RTDEProtocolError(InputError):
    """Bytes that are not a valid RTDE packet: a bad size, an unknown type, a truncated or overlong payload."""
