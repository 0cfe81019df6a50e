"""The error NatNet bytes raise when they do not follow the protocol."""

from __future__ import annotations

from stackbase.errors import InputError


class NatNetProtocolError(InputError):
    """Bytes that are not a valid NatNet packet: truncated, a size that does not match, an unsupported
    version, an unknown dataset type, or a value that cannot be encoded."""
