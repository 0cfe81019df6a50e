"""The error a socketcand element raises when it does not follow the protocol."""

from __future__ import annotations

from stackbase.errors import InputError


class SocketcandError(InputError):
    """An element that is not valid socketcand: no ``< ... >``, an unknown frame layout, a bad hex digit."""
