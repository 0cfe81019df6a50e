"""The SLCAN (Lawicel) ASCII CAN protocol python-can's ``slcan`` interface speaks, as a pure codec.

``codec``: frame and command lines, and a streaming decoder that resynchronises after garbage;
``adapter``: the device side, what a USB-serial CAN adapter answers (used by ``emulators.can_bus``).
"""

from protocols.slcan.errors import SlcanError

__all__ = ["SlcanError"]
