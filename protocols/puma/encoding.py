"""Fixed-point values of the Puma/Jaguar protocol, little-endian.

- 16.16 (int32, value * 65536): speed [motor RPM], position [motor revolutions], PID gains.
- 8.8 (int16, value * 256): current [A], bus and output voltage [V], temperature [degC], duty cycle.
- Plain little-endian unsigned integers: uint8 (fault bits, power flag, control mode, reference source),
  uint16 (encoder lines).

Facts (``puma_motor_driver/src/driver.cpp``): the scale factors, the byte order (the driver copies the
host's little-endian integer into the frame) and the conversion toward zero (a C cast) when encoding.

Decisions of this module:

- Encoding truncates toward zero like the real driver, so bytes compare equal with what it sends; a
  decoded value is exact (every raw integer is representable in a float).
- A finite value beyond the integer's range *saturates*: it is clipped to the extreme raw value, never
  wrapped around, and the result says so (:attr:`Encoded.saturated`); the caller decides whether that is a
  fault. NaN and Inf are refused (:class:`~protocols.puma.errors.PumaProtocolError`).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Final

from protocols.puma.errors import PumaProtocolError

FIXED16_16_SCALE: Final = 1 << 16
FIXED8_8_SCALE: Final = 1 << 8
INT32_MIN, INT32_MAX = -(1 << 31), (1 << 31) - 1
INT16_MIN, INT16_MAX = -(1 << 15), (1 << 15) - 1
FIXED16_16_MAX: Final = INT32_MAX / FIXED16_16_SCALE
FIXED16_16_MIN: Final = INT32_MIN / FIXED16_16_SCALE
FIXED8_8_MAX: Final = INT16_MAX / FIXED8_8_SCALE
FIXED8_8_MIN: Final = INT16_MIN / FIXED8_8_SCALE


@dataclass(frozen=True)
class Encoded:
    """Bytes of one encoded value, and whether the value was clipped to the representable range."""

    data: bytes
    saturated: bool


def _raw(value: float, scale: int, low: int, high: int, what: str) -> tuple[int, bool]:
    if isinstance(value, bool) or not isinstance(value, int | float):
        try:
            value = float(value)
        except (TypeError, ValueError) as exc:
            raise PumaProtocolError(f"{what} value must be a number, got {value!r}") from exc
    if not math.isfinite(value):
        raise PumaProtocolError(f"{what} value must be finite, got {value!r}")
    scaled = value * scale
    if scaled >= high + 1:
        return high, True
    if scaled <= low - 1:
        return low, True
    return int(scaled), False  # int() truncates toward zero


def encode_fixed16_16(value: float) -> Encoded:
    """A value as int32 16.16 little-endian (4 bytes), clipped to [-32768, 32768 - 2**-16]."""
    raw, saturated = _raw(value, FIXED16_16_SCALE, INT32_MIN, INT32_MAX, "16.16")
    return Encoded(struct.pack("<i", raw), saturated)


def decode_fixed16_16(data: bytes) -> float:
    """The value of 4 bytes of int32 16.16 little-endian."""
    if len(data) != 4:
        raise PumaProtocolError(f"a 16.16 value is 4 bytes, got {len(data)}")
    return struct.unpack("<i", data)[0] / FIXED16_16_SCALE


def encode_fixed8_8(value: float) -> Encoded:
    """A value as int16 8.8 little-endian (2 bytes), clipped to [-128, 128 - 2**-8]."""
    raw, saturated = _raw(value, FIXED8_8_SCALE, INT16_MIN, INT16_MAX, "8.8")
    return Encoded(struct.pack("<h", raw), saturated)


def decode_fixed8_8(data: bytes) -> float:
    """The value of 2 bytes of int16 8.8 little-endian."""
    if len(data) != 2:
        raise PumaProtocolError(f"an 8.8 value is 2 bytes, got {len(data)}")
    return struct.unpack("<h", data)[0] / FIXED8_8_SCALE


def encode_uint(value: int, size: int) -> bytes:
    """An unsigned integer of ``size`` bytes (1 or 2), little-endian; out of range is an error (no clipping:
    these are codes and counts, where a clipped value would be a different, wrong one)."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 1 << (8 * size):
        raise PumaProtocolError(f"a uint{8 * size} must be an integer in 0..{(1 << (8 * size)) - 1}, got {value!r}")
    return value.to_bytes(size, "little")


def decode_uint(data: bytes, size: int) -> int:
    """The unsigned little-endian integer of exactly ``size`` bytes."""
    if len(data) != size:
        raise PumaProtocolError(f"a uint{8 * size} is {size} bytes, got {len(data)}")
    return int.from_bytes(data, "little")
