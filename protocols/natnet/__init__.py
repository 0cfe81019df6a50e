"""OptiTrack NatNet (Motive's streaming protocol): packets both ways for NatNet 3.0, 3.1, 4.0 and 4.1.

Pure codec, no sockets: :mod:`protocols.natnet.packets` (header, CONNECT/SERVERINFO with the bitstream version a
client asks for, REQUEST/RESPONSE, model definitions, frames of data, message strings, keep-alive; the bytes
in :mod:`~protocols.natnet.wire`, model definitions in :mod:`~protocols.natnet.models`, frames in
:mod:`~protocols.natnet.frames`, each re-exported by ``packets``).
Motive's axis convention is not the codec's: the bridge states it in ``mocap_bridge.axes``, the emulators in
``emulators.mocap.motive_axes``.
"""

from protocols.natnet.errors import NatNetProtocolError

__all__ = ["NatNetProtocolError"]
