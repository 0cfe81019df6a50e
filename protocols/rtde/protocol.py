"""RTDE packets, both ways, as the public RTDE specification lays them out (big-endian throughout).

Every packet is a header ``>HB`` (uint16 size including the 3-byte header, uint8 type) and a payload.
One type code carries a request one way and a reply the other, so decoding needs the direction
(:class:`Sender`) and, for text messages, data packages and output setups, the negotiated protocol
version (1 or 2). Each packet is a frozen dataclass; ``encode(packet, version)`` and
``decode(data, sender, version)`` turn it into bytes and back, and :class:`PacketReader` splits a TCP
byte stream into packets. Data-package payloads are packed and unpacked by a :class:`Recipe`.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum, IntEnum

from protocols.rtde.errors import RTDEProtocolError
from protocols.rtde.framing import HEADER, HEADER_SIZE, MAX_PACKET_SIZE
from protocols.rtde.framing import PacketReader as PacketReader
from protocols.rtde.types import IN_USE, NOT_FOUND, FieldType

PROTOCOL_VERSIONS = (1, 2)


class PackageType(IntEnum):
    """RTDE package types: the ASCII letter of each as its uint8 code."""

    REQUEST_PROTOCOL_VERSION = ord("V")  # 86
    GET_URCONTROL_VERSION = ord("v")  # 118
    TEXT_MESSAGE = ord("M")  # 77
    DATA_PACKAGE = ord("U")  # 85
    CONTROL_PACKAGE_SETUP_OUTPUTS = ord("O")  # 79
    CONTROL_PACKAGE_SETUP_INPUTS = ord("I")  # 73
    CONTROL_PACKAGE_START = ord("S")  # 83
    CONTROL_PACKAGE_PAUSE = ord("P")  # 80


class Sender(Enum):
    """Who sent a packet: it decides whether a type code is read as a request or as a reply."""

    CLIENT = "client"
    CONTROLLER = "controller"


class MessageLevel(IntEnum):
    """Severity of a text message."""

    EXCEPTION = 0
    ERROR = 1
    WARNING = 2
    INFO = 3


# -- packets sent by the client ------------------------------------------------------------------------------


@dataclass(frozen=True)
class RequestProtocolVersion:
    """Client asks to speak a protocol version (uint16)."""

    version: int


@dataclass(frozen=True)
class GetControllerVersion:
    """Client asks for the controller's software version (empty payload)."""


@dataclass(frozen=True)
class SetupOutputs:
    """Client subscribes to output fields; ``frequency_hz`` (``>d``) is sent in protocol 2 only."""

    names: tuple[str, ...]
    frequency_hz: float | None = None


@dataclass(frozen=True)
class SetupInputs:
    """Client declares an input recipe: the fields its data packages for it will carry."""

    names: tuple[str, ...]


@dataclass(frozen=True)
class Start:
    """Client starts the data synchronisation (empty payload)."""


@dataclass(frozen=True)
class Pause:
    """Client pauses the data synchronisation (empty payload)."""


# -- packets sent by the controller --------------------------------------------------------------------------


@dataclass(frozen=True)
class ProtocolVersionReply:
    """Controller accepts (uint8 1) or refuses (0) the requested version."""

    accepted: bool


@dataclass(frozen=True)
class ControllerVersion:
    """Controller software version, four uint32: major, minor, bugfix, build (CB3 is 3.x, e-Series 5.x)."""

    major: int
    minor: int
    bugfix: int
    build: int


@dataclass(frozen=True)
class SetupOutputsReply:
    """Recipe id (uint8; protocol 2 only) and one type name per requested field, or ``NOT_FOUND``."""

    recipe_id: int | None
    types: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return NOT_FOUND not in self.types and IN_USE not in self.types


@dataclass(frozen=True)
class SetupInputsReply:
    """Recipe id (uint8) and one type name per requested field, or ``NOT_FOUND`` / ``IN_USE``."""

    recipe_id: int
    types: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return NOT_FOUND not in self.types and IN_USE not in self.types


@dataclass(frozen=True)
class StartReply:
    accepted: bool


@dataclass(frozen=True)
class PauseReply:
    accepted: bool


# -- packets sent both ways ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class TextMessage:
    """A log message. Protocol 2: uint8 length + message, uint8 length + source, uint8 level.
    Protocol 1: uint8 level, then the message to the end (no source)."""

    message: str
    source: str = ""
    level: MessageLevel = MessageLevel.INFO


@dataclass(frozen=True)
class DataPackage:
    """Field values packed by a recipe; ``recipe_id`` (uint8) leads the payload of every client's package (input
    recipes have an id in either protocol) and of the controller's in protocol 2; the controller's protocol-1
    packages carry none (its single output recipe has no id). So a package with an id is encoded with it and
    one without (None) without; :func:`decode_payload` reads the id by sender and version.
    Universal_Robots_Client_Library@c5d1e26c src/rtde/data_package.cpp:512-522 (the id in every package a client
    serializes) and :480-485 (read from the controller's only in protocol 2)."""

    recipe_id: int | None
    payload: bytes = field(repr=False)


Packet = (RequestProtocolVersion | GetControllerVersion | SetupOutputs | SetupInputs | Start | Pause
          | ProtocolVersionReply | ControllerVersion | SetupOutputsReply | SetupInputsReply | StartReply | PauseReply
          | TextMessage | DataPackage)


# -- recipes -------------------------------------------------------------------------------------------------


Value = bool | int | float | tuple[float, ...] | tuple[int, ...]


@dataclass(frozen=True)
class Recipe:
    """An ordered list of typed fields, the layout of a data package; ``recipe_id`` 1–255 (None in protocol 1)."""

    recipe_id: int | None
    names: tuple[str, ...]
    types: tuple[FieldType, ...]
    _struct: struct.Struct = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.names) != len(self.types):
            raise RTDEProtocolError(f"recipe has {len(self.names)} names but {len(self.types)} types")
        if self.recipe_id is not None and not 0 <= self.recipe_id <= 255:
            raise RTDEProtocolError(f"recipe id {self.recipe_id} is not a uint8")
        object.__setattr__(self, "_struct", struct.Struct(">" + "".join(t.code for t in self.types)))

    @classmethod
    def from_reply(cls, names: Sequence[str], reply: SetupOutputsReply | SetupInputsReply) -> Recipe:
        """The recipe a setup reply grants; a ``NOT_FOUND`` or ``IN_USE`` type is an error naming the fields."""
        if len(reply.types) != len(names):
            raise RTDEProtocolError(f"setup reply has {len(reply.types)} types for {len(names)} names")
        refused = [f"{n} ({t})" for n, t in zip(names, reply.types, strict=True) if t in (NOT_FOUND, IN_USE)]
        if refused:
            raise RTDEProtocolError("controller refused fields: " + ", ".join(refused))
        try:
            types = tuple(FieldType(t) for t in reply.types)
        except ValueError as error:
            raise RTDEProtocolError(f"unknown field type in setup reply: {error}") from None
        return cls(reply.recipe_id, tuple(names), types)

    @property
    def payload_size(self) -> int:
        """Size of the packed field values [bytes], without the recipe id."""
        return self._struct.size

    def pack(self, values: dict[str, Value]) -> DataPackage:
        """A data package carrying ``values[name]`` for every field of the recipe."""
        flat: list[object] = []
        for name, kind in zip(self.names, self.types, strict=True):
            try:
                value = values[name]
            except KeyError:
                raise RTDEProtocolError(f"no value for recipe field {name!r}") from None
            if kind.is_vector:
                items = tuple(value)  # type: ignore[arg-type]
                if len(items) != kind.count:
                    raise RTDEProtocolError(f"{name} needs {kind.count} values, got {len(items)}")
                flat.extend(items)
            else:
                flat.append(value)
        try:
            payload = self._struct.pack(*flat)
        except struct.error as error:
            raise RTDEProtocolError(f"cannot pack recipe {self.names}: {error}") from None
        return DataPackage(self.recipe_id, payload)

    def unpack(self, package: DataPackage) -> dict[str, Value]:
        """Field values of a data package of this recipe, by name (vectors as tuples)."""
        if package.recipe_id != self.recipe_id:
            raise RTDEProtocolError(f"data package has recipe id {package.recipe_id}, expected {self.recipe_id}")
        if len(package.payload) != self.payload_size:
            raise RTDEProtocolError(f"data package of recipe {self.recipe_id} has {len(package.payload)} bytes, "
                                    f"expected {self.payload_size}")
        flat = self._struct.unpack(package.payload)
        values: dict[str, Value] = {}
        i = 0
        for name, kind in zip(self.names, self.types, strict=True):
            if kind.is_vector:
                values[name] = tuple(flat[i:i + kind.count])
            else:
                values[name] = flat[i]
            i += kind.count
        return values


# -- encoding ------------------------------------------------------------------------------------------------


def _check_version(version: int) -> None:
    if version not in PROTOCOL_VERSIONS:
        raise RTDEProtocolError(f"protocol version {version} is not one of {PROTOCOL_VERSIONS}")


def _short_string(text: str, what: str) -> bytes:
    raw = text.encode("utf-8")
    if len(raw) > 255:
        raise RTDEProtocolError(f"{what} is {len(raw)} bytes; a text message field holds at most 255")
    return bytes([len(raw)]) + raw


def _csv(names: Sequence[str]) -> bytes:
    for name in names:
        if not name or "," in name:
            raise RTDEProtocolError(f"invalid field name {name!r}")
    return ",".join(names).encode("ascii")


def _recipe_id(recipe_id: int) -> bytes:
    if not 0 <= recipe_id <= 255:
        raise RTDEProtocolError(f"recipe id {recipe_id} is not a uint8")
    return bytes([recipe_id])


def _payload(packet: Packet, version: int) -> tuple[PackageType, bytes]:
    match packet:
        case RequestProtocolVersion(v):
            return PackageType.REQUEST_PROTOCOL_VERSION, struct.pack(">H", v)
        case ProtocolVersionReply(accepted):
            return PackageType.REQUEST_PROTOCOL_VERSION, struct.pack(">B", accepted)
        case GetControllerVersion():
            return PackageType.GET_URCONTROL_VERSION, b""
        case ControllerVersion(major, minor, bugfix, build):
            return PackageType.GET_URCONTROL_VERSION, struct.pack(">IIII", major, minor, bugfix, build)
        case TextMessage(message, source, level):
            if version == 1:
                return PackageType.TEXT_MESSAGE, bytes([level]) + message.encode("utf-8")
            return PackageType.TEXT_MESSAGE, (_short_string(message, "message") + _short_string(source, "source")
                                              + bytes([level]))
        case SetupOutputs(names, frequency_hz):
            if version == 1:
                return PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS, _csv(names)
            if frequency_hz is None:
                raise RTDEProtocolError("protocol 2 output setup needs a frequency")
            return PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS, struct.pack(">d", frequency_hz) + _csv(names)
        case SetupOutputsReply(recipe_id, types):
            head = b"" if version == 1 else _recipe_id(recipe_id if recipe_id is not None else 0)
            return PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS, head + _csv(types)
        case SetupInputs(names):
            return PackageType.CONTROL_PACKAGE_SETUP_INPUTS, _csv(names)
        case SetupInputsReply(recipe_id, types):
            return PackageType.CONTROL_PACKAGE_SETUP_INPUTS, _recipe_id(recipe_id) + _csv(types)
        case Start():
            return PackageType.CONTROL_PACKAGE_START, b""
        case StartReply(accepted):
            return PackageType.CONTROL_PACKAGE_START, struct.pack(">B", accepted)
        case Pause():
            return PackageType.CONTROL_PACKAGE_PAUSE, b""
        case PauseReply(accepted):
            return PackageType.CONTROL_PACKAGE_PAUSE, struct.pack(">B", accepted)
        case DataPackage(recipe_id, payload):
            if recipe_id is None:
                if version == 2:
                    raise RTDEProtocolError("protocol 2 data package needs a recipe id")
                return PackageType.DATA_PACKAGE, payload  # the controller's, protocol 1
            return PackageType.DATA_PACKAGE, _recipe_id(recipe_id) + payload
    raise RTDEProtocolError(f"not an RTDE packet: {packet!r}")


def encode(packet: Packet, version: int = 2) -> bytes:
    """The bytes of one packet, header included, in protocol ``version``."""
    _check_version(version)
    kind, payload = _payload(packet, version)
    size = HEADER_SIZE + len(payload)
    if size > MAX_PACKET_SIZE:
        raise RTDEProtocolError(f"packet of {size} bytes exceeds the {MAX_PACKET_SIZE}-byte limit")
    return HEADER.pack(size, kind) + payload


# -- decoding ------------------------------------------------------------------------------------------------


def _exact(payload: bytes, fmt: str, what: str) -> tuple[int, ...]:
    expected = struct.calcsize(fmt)
    if len(payload) != expected:
        raise RTDEProtocolError(f"{what} payload has {len(payload)} bytes, expected {expected}")
    return struct.unpack(fmt, payload)


def _empty(payload: bytes, what: str) -> None:
    if payload:
        raise RTDEProtocolError(f"{what} carries {len(payload)} unexpected payload bytes")


def _names(raw: bytes, what: str) -> tuple[str, ...]:
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise RTDEProtocolError(f"{what}: field list is not ASCII") from None
    # Clients such as ur_rtde end the list with a comma; empty entries carry no field.
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise RTDEProtocolError(f"{what}: empty field list")
    return names


def _text(payload: bytes, version: int) -> TextMessage:
    if version == 1:
        if not payload:
            raise RTDEProtocolError("text message (protocol 1) is empty")
        return TextMessage(payload[1:].decode("utf-8", "replace"), "", _level(payload[0]))
    pos = 0
    parts: list[str] = []
    for what in ("message", "source"):
        if pos >= len(payload):
            raise RTDEProtocolError(f"text message truncated before its {what} length")
        length = payload[pos]
        pos += 1
        if pos + length > len(payload):
            raise RTDEProtocolError(f"text message {what} truncated: {length} bytes announced")
        parts.append(payload[pos:pos + length].decode("utf-8", "replace"))
        pos += length
    if pos + 1 != len(payload):
        raise RTDEProtocolError(f"text message has {len(payload) - pos} bytes after its source, expected 1 (level)")
    return TextMessage(parts[0], parts[1], _level(payload[pos]))


def _level(raw: int) -> MessageLevel:
    try:
        return MessageLevel(raw)
    except ValueError:
        raise RTDEProtocolError(f"text message level {raw} is not one of 0-3") from None


def decode_payload(kind: int, payload: bytes, sender: Sender, version: int = 2) -> Packet:
    """The packet of type ``kind`` with ``payload``, as sent by ``sender`` in protocol ``version``."""
    _check_version(version)
    try:
        package = PackageType(kind)
    except ValueError:
        raise RTDEProtocolError(f"unknown RTDE package type {kind} ({chr(kind)!r})") from None
    from_client = sender is Sender.CLIENT
    match package:
        case PackageType.REQUEST_PROTOCOL_VERSION:
            if from_client:
                return RequestProtocolVersion(_exact(payload, ">H", "protocol version request")[0])
            return ProtocolVersionReply(bool(_exact(payload, ">B", "protocol version reply")[0]))
        case PackageType.GET_URCONTROL_VERSION:
            if from_client:
                _empty(payload, "controller version request")
                return GetControllerVersion()
            return ControllerVersion(*_exact(payload, ">IIII", "controller version"))
        case PackageType.TEXT_MESSAGE:
            return _text(payload, version)
        case PackageType.DATA_PACKAGE:
            if version == 1 and not from_client:
                return DataPackage(None, bytes(payload))
            if not payload:
                raise RTDEProtocolError("data package has no recipe id")
            return DataPackage(payload[0], bytes(payload[1:]))
        case PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS:
            if from_client:
                if version == 1:
                    return SetupOutputs(_names(payload, "output setup"))
                if len(payload) < 8:
                    raise RTDEProtocolError("output setup truncated before its frequency")
                (frequency,) = struct.unpack_from(">d", payload)
                return SetupOutputs(_names(payload[8:], "output setup"), frequency)
            if version == 1:
                return SetupOutputsReply(None, _names(payload, "output setup reply"))
            if not payload:
                raise RTDEProtocolError("output setup reply has no recipe id")
            return SetupOutputsReply(payload[0], _names(payload[1:], "output setup reply"))
        case PackageType.CONTROL_PACKAGE_SETUP_INPUTS:
            if from_client:
                return SetupInputs(_names(payload, "input setup"))
            if not payload:
                raise RTDEProtocolError("input setup reply has no recipe id")
            return SetupInputsReply(payload[0], _names(payload[1:], "input setup reply"))
        case PackageType.CONTROL_PACKAGE_START:
            if from_client:
                _empty(payload, "start request")
                return Start()
            return StartReply(bool(_exact(payload, ">B", "start reply")[0]))
        case PackageType.CONTROL_PACKAGE_PAUSE:
            if from_client:
                _empty(payload, "pause request")
                return Pause()
            return PauseReply(bool(_exact(payload, ">B", "pause reply")[0]))
    raise RTDEProtocolError(f"unhandled package type {package!r}")  # pragma: no cover


def decode(data: bytes, sender: Sender, version: int = 2) -> Packet:
    """The one packet ``data`` holds exactly (header included)."""
    if len(data) < HEADER_SIZE:
        raise RTDEProtocolError(f"{len(data)} bytes cannot hold the 3-byte header")
    size, kind = HEADER.unpack_from(data)
    if size < HEADER_SIZE:
        raise RTDEProtocolError(f"header announces {size} bytes, less than the header itself")
    if size != len(data):
        raise RTDEProtocolError(f"header announces {size} bytes but {len(data)} were given")
    return decode_payload(kind, data[HEADER_SIZE:], sender, version)
