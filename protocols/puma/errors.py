"""The error a Puma CAN frame or value raises when it does not follow the protocol."""

from __future__ import annotations

from stackbase.errors import InputError


class PumaProtocolError(InputError):
    """A frame or value that is not valid Puma/Jaguar CAN: an unknown id, a wrong length, a NaN or Inf value."""
