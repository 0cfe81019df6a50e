"""Typed Puma CAN frames: one frozen dataclass per message, ``to_frame()`` and :func:`decode`.

A frame is ``(arbitration_id, data)``: a 29-bit extended id and 0..8 data bytes. Three kinds exist
(facts: ``puma_motor_driver/src/driver.cpp`` and PROTOCOLS.md):

- a *value* frame carries data: a command or configuration write from the host (``SpeedSet``,
  ``SpeedP``, ``EncoderLines``, ...), or a driver's reply to a request (``StatusSpeed``, ...). The same
  class serves both directions: a driver answers a request on the same id, with the data;
- a :class:`Request` is a value id with no data ("send me this value");
- a data-less *command*: a mode enable/disable (``SpeedEnable``, ...) and the system frames
  (``SystemHalt``, ``SystemResume``, ``Heartbeat``, ``Enumerate``, ``SystemReset``, broadcast device type
  and manufacturer; device number 0 = every device).

Units: 16.16 values are motor RPM (speed), motor revolutions (position) or a plain gain; 8.8 values are
amperes, volts, degrees Celsius, or the duty-cycle value exactly as the real driver sends it (it writes
the command ``cmd`` as 8.8 and reads the duty-cycle status as 8.8 / 128). Encoding clips an out-of-range
value (:attr:`saturated` tells), a NaN/Inf value or a bad device number raises PumaProtocolError.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, Final

from protocols.puma import ids
from protocols.puma.encoding import (
    Encoded,
    decode_fixed8_8,
    decode_fixed16_16,
    decode_uint,
    encode_fixed8_8,
    encode_fixed16_16,
    encode_uint,
)
from protocols.puma.errors import PumaProtocolError

MAX_DATA: Final = 8


def _check_device(device: int) -> None:
    if isinstance(device, bool) or not isinstance(device, int) or not 0 <= device <= ids.DEVICE_NUMBER_MASK:
        raise PumaProtocolError(f"a device number is an integer in 0..63, got {device!r}")


@dataclass(frozen=True)
class _Frame:
    device: int
    API: ClassVar[int]

    def __post_init__(self) -> None:
        _check_device(self.device)

    @property
    def arbitration_id(self) -> int:
        return self.API | self.device

    def _data(self) -> bytes:
        return b""

    def to_frame(self) -> tuple[int, bytes]:
        """The frame: (29-bit arbitration id, data bytes)."""
        return self.arbitration_id, self._data()


_FIXED_ENCODERS: dict[str, Callable[[float], Encoded]] = {"16.16": encode_fixed16_16, "8.8": encode_fixed8_8}
"""The fixed-point formats of the Puma protocol: speed and position 16.16, current, voltage, temperature 8.8."""


@dataclass(frozen=True)
class _Fixed(_Frame):
    """A frame carrying one fixed-point value; the subclass names the encoding (16.16 or 8.8)."""

    value: float
    _format: ClassVar[str]  # a key of _FIXED_ENCODERS

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.value, bool) or not isinstance(self.value, int | float) or not math.isfinite(self.value):
            raise PumaProtocolError(f"{type(self).__name__} value must be a finite number, got {self.value!r}")

    @property
    def saturated(self) -> bool:
        """Whether the value is beyond the encoding's range and is sent clipped."""
        return _FIXED_ENCODERS[self._format](self.value).saturated

    def _data(self) -> bytes:
        return _FIXED_ENCODERS[self._format](self.value).data


@dataclass(frozen=True)
class _Fixed16(_Fixed):
    _format = "16.16"


@dataclass(frozen=True)
class _Fixed8(_Fixed):
    _format = "8.8"


@dataclass(frozen=True)
class _Uint8(_Frame):
    value: int

    def __post_init__(self) -> None:
        super().__post_init__()
        encode_uint(self.value, 1)

    def _data(self) -> bytes:
        return encode_uint(self.value, 1)


@dataclass(frozen=True)
class _Uint16(_Frame):
    value: int

    def __post_init__(self) -> None:
        super().__post_init__()
        encode_uint(self.value, 2)

    def _data(self) -> bytes:
        return encode_uint(self.value, 2)


# Value frames: commands and configuration the host writes, status the drivers reply with.
@dataclass(frozen=True)
class VoltageSet(_Fixed8):
    """Duty-cycle command (voltage mode), 8.8 of the command value."""
    API: ClassVar[int] = ids.VOLTAGE_SET


@dataclass(frozen=True)
class SpeedSet(_Fixed16):
    """Speed set-point [motor RPM], 16.16; a request on this id returns the current set-point."""
    API: ClassVar[int] = ids.SPEED_SET


@dataclass(frozen=True)
class SpeedP(_Fixed16):
    """Speed loop proportional gain, 16.16."""
    API: ClassVar[int] = ids.SPEED_P


@dataclass(frozen=True)
class SpeedI(_Fixed16):
    """Speed loop integral gain, 16.16."""
    API: ClassVar[int] = ids.SPEED_I


@dataclass(frozen=True)
class SpeedD(_Fixed16):
    """Speed loop derivative gain, 16.16."""
    API: ClassVar[int] = ids.SPEED_D


@dataclass(frozen=True)
class SpeedReference(_Uint8):
    """Speed feedback source (a ReferenceSource; the real driver sets QUADRATURE_ENCODER)."""
    API: ClassVar[int] = ids.SPEED_REFERENCE


@dataclass(frozen=True)
class PositionReference(_Uint8):
    """Position feedback source (a ReferenceSource; the real driver sets ENCODER)."""
    API: ClassVar[int] = ids.POSITION_REFERENCE


@dataclass(frozen=True)
class EncoderLines(_Uint16):
    """Encoder counts per motor revolution, uint16."""
    API: ClassVar[int] = ids.CONFIG_ENCODER_LINES


@dataclass(frozen=True)
class StatusDutyCycle(_Fixed8):
    """Output duty cycle, 8.8 (the real driver divides the value by 128)."""
    API: ClassVar[int] = ids.STATUS_DUTY_CYCLE


@dataclass(frozen=True)
class StatusBusVoltage(_Fixed8):
    """Bus voltage [V], 8.8."""
    API: ClassVar[int] = ids.STATUS_BUS_VOLTAGE


@dataclass(frozen=True)
class StatusCurrent(_Fixed8):
    """Motor current [A], 8.8."""
    API: ClassVar[int] = ids.STATUS_CURRENT


@dataclass(frozen=True)
class StatusTemperature(_Fixed8):
    """Driver temperature [degC], 8.8."""
    API: ClassVar[int] = ids.STATUS_TEMPERATURE


@dataclass(frozen=True)
class StatusPosition(_Fixed16):
    """Motor position [revolutions], 16.16."""
    API: ClassVar[int] = ids.STATUS_POSITION


@dataclass(frozen=True)
class StatusSpeed(_Fixed16):
    """Motor speed [RPM], 16.16."""
    API: ClassVar[int] = ids.STATUS_SPEED


@dataclass(frozen=True)
class StatusFault(_Uint8):
    """Fault bits (ids.Fault), 0 = none."""
    API: ClassVar[int] = ids.STATUS_FAULT


@dataclass(frozen=True)
class StatusPower(_Uint8):
    """Power flag: non-zero after a driver power-up; the host writes it (uint8) to clear it."""
    API: ClassVar[int] = ids.STATUS_POWER


@dataclass(frozen=True)
class StatusControlMode(_Uint8):
    """Current control mode (ids.ControlMode)."""
    API: ClassVar[int] = ids.STATUS_CONTROL_MODE


@dataclass(frozen=True)
class StatusOutputVoltage(_Fixed8):
    """Output voltage [V], 8.8."""
    API: ClassVar[int] = ids.STATUS_OUTPUT_VOLTAGE


@dataclass(frozen=True)
class StatusAnalogInput(_Fixed8):
    """Analog input, 8.8 (a Clearpath extension)."""
    API: ClassVar[int] = ids.STATUS_ANALOG_INPUT


# Data-less commands.
@dataclass(frozen=True)
class VoltageEnable(_Frame):
    """Enter voltage (duty-cycle) mode."""
    API: ClassVar[int] = ids.VOLTAGE_ENABLE


@dataclass(frozen=True)
class VoltageDisable(_Frame):
    """Leave voltage mode."""
    API: ClassVar[int] = ids.VOLTAGE_DISABLE


@dataclass(frozen=True)
class SpeedEnable(_Frame):
    """Enter closed-loop speed mode."""
    API: ClassVar[int] = ids.SPEED_ENABLE


@dataclass(frozen=True)
class SpeedDisable(_Frame):
    """Leave speed mode."""
    API: ClassVar[int] = ids.SPEED_DISABLE


@dataclass(frozen=True)
class SystemHalt(_Frame):
    """Halt the motors (device 0 = every device)."""
    API: ClassVar[int] = ids.SYSTEM_HALT
    device: int = 0


@dataclass(frozen=True)
class SystemResume(_Frame):
    """Resume after a halt (device 0 = every device)."""
    API: ClassVar[int] = ids.SYSTEM_RESUME
    device: int = 0


@dataclass(frozen=True)
class SystemReset(_Frame):
    """Reset the devices (device 0 = every device)."""
    API: ClassVar[int] = ids.SYSTEM_RESET
    device: int = 0


@dataclass(frozen=True)
class Heartbeat(_Frame):
    """The broadcast heartbeat (the real ROS driver has it commented out: it sends none)."""
    API: ClassVar[int] = ids.HEARTBEAT
    device: int = 0


@dataclass(frozen=True)
class Enumerate(_Frame):
    """Ask every device to announce itself."""
    API: ClassVar[int] = ids.ENUMERATE
    device: int = 0


VALUE_FRAMES: Final[dict[int, type[_Frame]]] = {cls.API: cls for cls in (
    VoltageSet, SpeedSet, SpeedP, SpeedI, SpeedD, SpeedReference, PositionReference, EncoderLines,
    StatusDutyCycle, StatusBusVoltage, StatusCurrent, StatusTemperature, StatusPosition, StatusSpeed,
    StatusFault, StatusPower, StatusControlMode, StatusOutputVoltage, StatusAnalogInput)}
"""Value frames by API id (device number 0)."""
DATALESS_FRAMES: Final[dict[int, type[_Frame]]] = {cls.API: cls for cls in (
    VoltageEnable, VoltageDisable, SpeedEnable, SpeedDisable, SystemHalt, SystemResume, SystemReset, Heartbeat,
    Enumerate)}
"""Data-less commands by API id (device number 0)."""
_SIZE: Final = {_Fixed16: 4, _Fixed8: 2, _Uint8: 1, _Uint16: 2}


def data_size(cls: type[_Frame]) -> int:
    """The data length of a frame class (0 for a data-less command)."""
    for base, size in _SIZE.items():
        if issubclass(cls, base):
            return size
    return 0


@dataclass(frozen=True)
class Request:
    """A request for a value: the value frame's id with no data; the driver replies on the same id."""

    api: int
    device: int

    def __post_init__(self) -> None:
        _check_device(self.device)
        if self.api not in VALUE_FRAMES:
            raise PumaProtocolError(f"0x{self.api:08X} is not a value a Puma driver can be asked for")

    @classmethod
    def of(cls, message_type: type[_Frame], device: int) -> Request:
        """The request for ``message_type`` (e.g. ``Request.of(StatusSpeed, 5)``)."""
        return cls(message_type.API, device)

    @property
    def arbitration_id(self) -> int:
        return self.api | self.device

    @property
    def message_type(self) -> type[_Frame]:
        """The class of the reply."""
        return VALUE_FRAMES[self.api]

    def to_frame(self) -> tuple[int, bytes]:
        """The frame: (29-bit arbitration id, no data)."""
        return self.arbitration_id, b""


PumaMessage = _Frame | Request
"""Any decoded Puma frame."""


def decode(arbitration_id: int, data: bytes) -> PumaMessage:
    """The typed message of a frame; PumaProtocolError for an unknown id, a wrong data length or bad data."""
    fields = ids.parse_id(arbitration_id)
    api, device = fields.api, fields.device_number
    data = bytes(data)
    if len(data) > MAX_DATA:
        raise PumaProtocolError(f"a CAN frame carries at most 8 data bytes, got {len(data)}")
    command = DATALESS_FRAMES.get(api)
    if command is not None:
        if data:
            raise PumaProtocolError(
                f"{command.__name__} (0x{arbitration_id:08X}) carries no data, got {len(data)} bytes")
        return command(device=device)
    value_type = VALUE_FRAMES.get(api)
    if value_type is None:
        raise PumaProtocolError(f"unknown Puma frame id 0x{arbitration_id:08X} ({fields})")
    if not data:
        return Request(api, device)
    size = data_size(value_type)
    if len(data) != size:
        raise PumaProtocolError(f"{value_type.__name__} (0x{arbitration_id:08X}) carries {size} bytes, got {len(data)}")
    value: float | int
    if issubclass(value_type, _Fixed16):
        value = decode_fixed16_16(data)
    elif issubclass(value_type, _Fixed8):
        value = decode_fixed8_8(data)
    else:
        value = decode_uint(data, size)
    return value_type(device, value)  # type: ignore[call-arg]
