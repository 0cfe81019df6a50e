"""The error an SLCAN (Lawicel) line raises when it does not follow the protocol."""

from __future__ import annotations

from stackbase.errors import InputError


class SlcanError(InputError):
    """A line that is not valid SLCAN: an unknown command, a bad id, length or hex digit, an overlong line."""
