"""A classic CAN frame, the value every CAN codec and the emulated bus pass around (no protocol of its own)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from stackbase.errors import InputError

STANDARD_ID_MAX: Final = 0x7FF
EXTENDED_ID_MAX: Final = 0x1FFF_FFFF


class CanFrameError(InputError):
    """A CAN frame that cannot exist: an id beyond 11/29 bits, more than 8 bytes, a remote frame with data."""


@dataclass(frozen=True)
class CanFrame:
    """A classic CAN frame: a data frame, or a remote frame (``is_remote``: no data, only a length)."""

    arbitration_id: int
    data: bytes = b""
    is_extended: bool = True
    is_remote: bool = False
    dlc: int | None = None
    """A remote frame's requested length (None becomes 0); None for a data frame (its length is ``len(data)``)."""

    def __post_init__(self) -> None:
        limit = EXTENDED_ID_MAX if self.is_extended else STANDARD_ID_MAX
        if isinstance(self.arbitration_id, bool) or not isinstance(self.arbitration_id, int) \
                or not 0 <= self.arbitration_id <= limit:
            raise CanFrameError(f"a {'29' if self.is_extended else '11'}-bit id must be in 0..0x{limit:X}, "
                             f"got {self.arbitration_id!r}")
        object.__setattr__(self, "data", bytes(self.data))
        if len(self.data) > 8:
            raise CanFrameError(f"a classic CAN frame carries at most 8 bytes, got {len(self.data)}")
        if self.is_remote and self.data:
            raise CanFrameError("a remote frame carries no data")
        if self.dlc is not None and not (self.is_remote and 0 <= self.dlc <= 8):
            raise CanFrameError(f"dlc is a remote frame's length in 0..8, got {self.dlc!r}")
        if self.is_remote and self.dlc is None:
            object.__setattr__(self, "dlc", 0)

    @property
    def length(self) -> int:
        """The DLC on the wire."""
        return (self.dlc or 0) if self.is_remote else len(self.data)
