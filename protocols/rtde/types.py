"""RTDE field types: their names on the wire, their big-endian ``struct`` codes and their sizes."""

from __future__ import annotations

import struct
from enum import Enum


class FieldType(Enum):
    """One RTDE data type; ``value`` is the name the controller sends back in a setup reply."""

    BOOL = "BOOL"
    UINT8 = "UINT8"
    UINT32 = "UINT32"
    INT32 = "INT32"
    UINT64 = "UINT64"
    DOUBLE = "DOUBLE"
    VECTOR3D = "VECTOR3D"
    VECTOR6D = "VECTOR6D"
    VECTOR6INT32 = "VECTOR6INT32"
    VECTOR6UINT32 = "VECTOR6UINT32"

    @property
    def code(self) -> str:
        """The ``struct`` format of one value, without the byte-order prefix (``6d`` for VECTOR6D)."""
        return _CODES[self]

    @property
    def count(self) -> int:
        """Number of scalars in one value (1, 3 or 6)."""
        return 6 if self.value.startswith("VECTOR6") else 3 if self.value.startswith("VECTOR3") else 1

    @property
    def size(self) -> int:
        """Encoded size of one value [bytes]."""
        return struct.calcsize(">" + self.code)

    @property
    def is_vector(self) -> bool:
        return self.count > 1


_CODES: dict[FieldType, str] = {
    FieldType.BOOL: "?",
    FieldType.UINT8: "B",
    FieldType.UINT32: "I",
    FieldType.INT32: "i",
    FieldType.UINT64: "Q",
    FieldType.DOUBLE: "d",
    FieldType.VECTOR3D: "3d",
    FieldType.VECTOR6D: "6d",
    FieldType.VECTOR6INT32: "6i",
    FieldType.VECTOR6UINT32: "6I",
}

NOT_FOUND = "NOT_FOUND"
"""Setup reply in place of a type: the controller knows no field of that name."""

IN_USE = "IN_USE"
"""Setup-inputs reply in place of a type: another client (or a fieldbus) already writes that input."""
