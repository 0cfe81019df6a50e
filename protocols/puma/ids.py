"""The 29-bit arbitration ids of the Puma (Jaguar-compatible) motor drivers on the Ridgeback's CAN bus.

An id is five bit fields (facts from ``puma_motor_driver/include/puma_motor_driver/can_proto.hpp``)::

    bits 28..24 device type   (motor 0x02, broadcast/system 0x00)
    bits 23..16 manufacturer  (Luminary Micro "LM" 0x02, broadcast/system 0x00)
    bits 15..10 API class     (voltage 0, speed 1, voltage compensation 2, position 3, current 4,
                               status 5, periodic status 6, configuration 7, ack 8)
    bits  9..6  API index     (the message within its class)
    bits  5..0  device number (0 = broadcast)

The API constants below are ids with device number 0: OR (``|``) a device number in, or use
:func:`with_device`. The numbers PROTOCOLS.md lists (speed set 0x02020480, ...) are checked by
tests/test_puma_protocol.py. Which device drives which wheel is not the protocol's: the driver and the emulator
each state it (``drivers/ridgeback/wiring.py``, ``emulators/ridgeback/wiring.py``).

Facts taken from the Clearpath sources (never their code):

- can_proto.hpp: the field masks and shifts, the device types and manufacturers, every API class and index
  below, the system API ids (halt 0, reset 1, device assign 2, device query 3, heartbeat 5, sync 6,
  update 7, firmware version 8, enumerate 9, resume 10; device type 0 and manufacturer 0, so the heartbeat
  is 0x00000140), the control modes (voltage 0, current 1, speed 2, position 3, voltage compensation 4),
  the reference sources (encoder 0, potentiometer 1, inverted encoder 2, quadrature encoder 3, none 0xFF)
  and the fault bits (current 0x01, temperature 0x02, bus voltage 0x04, gate drive 0x08, comm 0x10).
- src/driver.cpp: a mode *enable* (speed, voltage) is the id with no data; a status or configuration
  *request* is also the id with no data (src/driver.cpp only sends data-less frames on the ids of
  :data:`DATALESS_COMMANDS` as commands), and the reply carries the data.
- src/multi_puma_node.cpp: the heartbeat call is commented out (the real driver sends no heartbeat).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Final

from protocols.puma.errors import PumaProtocolError

ID_MASK: Final = 0x1FFF_FFFF
DEVICE_NUMBER_MASK: Final = 0x3F
DEVICE_TYPE_SHIFT: Final = 24
MANUFACTURER_SHIFT: Final = 16
API_CLASS_SHIFT: Final = 10
API_INDEX_SHIFT: Final = 6


class DeviceType(IntEnum):
    BROADCAST = 0x00
    ROBOT = 0x01
    MOTOR = 0x02
    RELAY = 0x03
    GYRO = 0x04
    ACCELEROMETER = 0x05
    ULTRASONIC = 0x06
    GEAR_TOOTH = 0x07
    FIRMWARE_UPDATE = 0x1F


class Manufacturer(IntEnum):
    BROADCAST = 0x00
    NATIONAL_INSTRUMENTS = 0x01
    LUMINARY_MICRO = 0x02
    DEKA = 0x03


class ApiClass(IntEnum):
    """The API classes of a motor controller (device type MOTOR, manufacturer LUMINARY_MICRO)."""

    VOLTAGE = 0
    SPEED = 1
    VOLTAGE_COMPENSATION = 2
    POSITION = 3
    CURRENT = 4
    STATUS = 5
    PERIODIC_STATUS = 6
    CONFIGURATION = 7
    ACK = 8


class SystemApi(IntEnum):
    """The system-level API (device type and manufacturer BROADCAST, class 0): the API index."""

    HALT = 0
    RESET = 1
    DEVICE_ASSIGN = 2
    DEVICE_QUERY = 3
    HEARTBEAT = 5
    SYNC = 6
    UPDATE = 7
    FIRMWARE_VERSION = 8
    ENUMERATE = 9
    RESUME = 10


class ControlMode(IntEnum):
    """The value of the control-mode status (STATUS_CONTROL_MODE)."""

    VOLTAGE = 0
    CURRENT = 1
    SPEED = 2
    POSITION = 3
    VOLTAGE_COMPENSATION = 4


class ReferenceSource(IntEnum):
    """The value of the speed and position reference configuration (SPEED_REFERENCE, POSITION_REFERENCE)."""

    ENCODER = 0x00
    POTENTIOMETER = 0x01
    INVERTED_ENCODER = 0x02
    QUADRATURE_ENCODER = 0x03
    NONE = 0xFF


class Fault(IntEnum):
    """Bits of the fault status (STATUS_FAULT); 0 = no fault."""

    CURRENT = 0x01
    TEMPERATURE = 0x02
    BUS_VOLTAGE = 0x04
    GATE_DRIVE = 0x08
    COMMUNICATION = 0x10


@dataclass(frozen=True)
class ArbitrationId:
    """The five bit fields of a 29-bit id."""

    device_type: int
    manufacturer: int
    api_class: int
    api_index: int
    device_number: int

    def __post_init__(self) -> None:
        self.value  # range-checks every field  # noqa: B018

    @property
    def value(self) -> int:
        """The 29-bit id."""
        return build_id(self.device_type, self.manufacturer, self.api_class, self.api_index, self.device_number)

    @property
    def api(self) -> int:
        """The id without its device number (the API constant it matches)."""
        return self.value & ~DEVICE_NUMBER_MASK


def build_id(device_type: int, manufacturer: int, api_class: int, api_index: int, device_number: int = 0) -> int:
    """The 29-bit id of the five fields (each range-checked: PumaProtocolError when out of its field)."""
    for name, value, limit in (("device_type", device_type, 0x1F), ("manufacturer", manufacturer, 0xFF),
                               ("api_class", api_class, 0x3F), ("api_index", api_index, 0x0F),
                               ("device_number", device_number, DEVICE_NUMBER_MASK)):
        if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= limit:
            raise PumaProtocolError(f"{name} must be an integer in 0..{limit}, got {value!r}")
    return (device_type << DEVICE_TYPE_SHIFT | manufacturer << MANUFACTURER_SHIFT | api_class << API_CLASS_SHIFT
            | api_index << API_INDEX_SHIFT | device_number)


def parse_id(arbitration_id: int) -> ArbitrationId:
    """The five fields of a 29-bit id (PumaProtocolError when it is not a 29-bit unsigned integer)."""
    if not isinstance(arbitration_id, int) or isinstance(arbitration_id, bool) or not 0 <= arbitration_id <= ID_MASK:
        raise PumaProtocolError(f"an arbitration id must be an integer in 0..0x1FFFFFFF, got {arbitration_id!r}")
    return ArbitrationId(device_type=arbitration_id >> DEVICE_TYPE_SHIFT & 0x1F,
                         manufacturer=arbitration_id >> MANUFACTURER_SHIFT & 0xFF,
                         api_class=arbitration_id >> API_CLASS_SHIFT & 0x3F,
                         api_index=arbitration_id >> API_INDEX_SHIFT & 0x0F,
                         device_number=arbitration_id & DEVICE_NUMBER_MASK)


def device_number_of(arbitration_id: int) -> int:
    """The device number (bits 5..0) of an id."""
    return parse_id(arbitration_id).device_number


def api_of(arbitration_id: int) -> int:
    """The id without its device number."""
    return parse_id(arbitration_id).api


def with_device(api: int, device_number: int) -> int:
    """An API constant with a device number ORed in (both range-checked)."""
    fields = parse_id(api)
    if fields.device_number:
        raise PumaProtocolError(f"0x{api:08X} already carries device number {fields.device_number}")
    return build_id(fields.device_type, fields.manufacturer, fields.api_class, fields.api_index, device_number)


def _motor(api_class: ApiClass, api_index: int) -> int:
    return build_id(DeviceType.MOTOR, Manufacturer.LUMINARY_MICRO, api_class, api_index)


def _system(api: SystemApi) -> int:
    return build_id(DeviceType.BROADCAST, Manufacturer.BROADCAST, 0, api)


# Voltage (duty cycle) control.
VOLTAGE_ENABLE: Final = _motor(ApiClass.VOLTAGE, 0)
VOLTAGE_DISABLE: Final = _motor(ApiClass.VOLTAGE, 1)
VOLTAGE_SET: Final = _motor(ApiClass.VOLTAGE, 2)
# Speed control.
SPEED_ENABLE: Final = _motor(ApiClass.SPEED, 0)
SPEED_DISABLE: Final = _motor(ApiClass.SPEED, 1)
SPEED_SET: Final = _motor(ApiClass.SPEED, 2)
SPEED_P: Final = _motor(ApiClass.SPEED, 3)
SPEED_I: Final = _motor(ApiClass.SPEED, 4)
SPEED_D: Final = _motor(ApiClass.SPEED, 5)
SPEED_REFERENCE: Final = _motor(ApiClass.SPEED, 6)
# Position control: only its reference is configured by the real driver.
POSITION_REFERENCE: Final = _motor(ApiClass.POSITION, 6)
# Status.
STATUS_DUTY_CYCLE: Final = _motor(ApiClass.STATUS, 0)  # "output voltage" as a duty cycle
STATUS_BUS_VOLTAGE: Final = _motor(ApiClass.STATUS, 1)
STATUS_CURRENT: Final = _motor(ApiClass.STATUS, 2)
STATUS_TEMPERATURE: Final = _motor(ApiClass.STATUS, 3)
STATUS_POSITION: Final = _motor(ApiClass.STATUS, 4)
STATUS_SPEED: Final = _motor(ApiClass.STATUS, 5)
STATUS_LIMIT: Final = _motor(ApiClass.STATUS, 6)
STATUS_FAULT: Final = _motor(ApiClass.STATUS, 7)
STATUS_POWER: Final = _motor(ApiClass.STATUS, 8)
STATUS_CONTROL_MODE: Final = _motor(ApiClass.STATUS, 9)
STATUS_OUTPUT_VOLTAGE: Final = _motor(ApiClass.STATUS, 10)
STATUS_ANALOG_INPUT: Final = _motor(ApiClass.STATUS, 15)  # a Clearpath extension
# Configuration.
CONFIG_ENCODER_LINES: Final = _motor(ApiClass.CONFIGURATION, 1)
# System frames (broadcast device type and manufacturer; device number 0 = every device).
SYSTEM_HALT: Final = _system(SystemApi.HALT)
SYSTEM_RESET: Final = _system(SystemApi.RESET)
HEARTBEAT: Final = _system(SystemApi.HEARTBEAT)
SYNC: Final = _system(SystemApi.SYNC)
ENUMERATE: Final = _system(SystemApi.ENUMERATE)
SYSTEM_RESUME: Final = _system(SystemApi.RESUME)

DATALESS_COMMANDS: Final = frozenset({VOLTAGE_ENABLE, VOLTAGE_DISABLE, SPEED_ENABLE, SPEED_DISABLE})
"""Motor APIs whose data-less frame is a command (enter/leave a control mode), not a request."""
