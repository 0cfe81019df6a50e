"""The Puma (Jaguar-compatible) motor drivers' CAN protocol of the Ridgeback base, as a pure codec.

``ids``: the 29-bit arbitration id's fields and every API id;
``encoding``: 16.16 and 8.8 fixed point; ``messages``: typed frames and ``decode``; ``units``: wheel
rad/s <-> motor RPM through a gear ratio; ``sequence``: what the real host driver sends (configuration, periodic
requests). Both the Ridgeback ``can`` driver backend and the Puma emulator import it.
"""

from protocols.puma.errors import PumaProtocolError

__all__ = ["PumaProtocolError"]
