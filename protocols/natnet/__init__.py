"""OptiTrack NatNet (Motive's streaming protocol): packets both ways for NatNet 3.0, 3.1, 4.0 and 4.1.

Pure codec, no sockets: :mod:`protocols.natnet.packets` (header, CONNECT/SERVERINFO with the bitstream
version a client asks for, REQUEST/RESPONSE, model definitions, frames of data, message strings, keep-alive)
and :mod:`protocols.natnet.axes` (Motive's y-up convention to the stack's z-up world and back).
"""

from protocols.natnet.errors import NatNetProtocolError

__all__ = ["NatNetProtocolError"]
