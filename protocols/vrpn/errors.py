"""The error VRPN bytes raise when they do not follow the protocol."""

from __future__ import annotations

from stackbase.errors import InputError


class VrpnProtocolError(InputError):
    """Bytes that are not VRPN: a foreign or incompatible cookie, a message length out of range, a truncated or
    oversized body, a description whose name does not fit, a lob datagram without a port."""
