"""Universal Robots' Real-Time Data Exchange (RTDE, TCP 30004): packets, field types and field names.

A pure codec: no sockets, threads or clocks. ``protocol`` encodes and decodes every package type both
ways, ``types`` holds the field types, ``fields`` the controller's field names and their types.
"""

from protocols.rtde.errors import RTDEProtocolError
from protocols.rtde.fields import INPUTS, OUTPUTS
from protocols.rtde.protocol import (
    ControllerVersion,
    DataPackage,
    GetControllerVersion,
    MessageLevel,
    PackageType,
    PacketReader,
    Pause,
    PauseReply,
    ProtocolVersionReply,
    Recipe,
    RequestProtocolVersion,
    Sender,
    SetupInputs,
    SetupInputsReply,
    SetupOutputs,
    SetupOutputsReply,
    Start,
    StartReply,
    TextMessage,
    decode,
    decode_payload,
    encode,
)
from protocols.rtde.types import IN_USE, NOT_FOUND, FieldType

__all__ = [
    "IN_USE", "INPUTS", "NOT_FOUND", "OUTPUTS", "ControllerVersion", "DataPackage", "FieldType",
    "GetControllerVersion", "MessageLevel", "PackageType", "PacketReader", "Pause", "PauseReply",
    "ProtocolVersionReply", "RTDEProtocolError", "Recipe", "RequestProtocolVersion", "Sender", "SetupInputs",
    "SetupInputsReply", "SetupOutputs", "SetupOutputsReply", "Start", "StartReply", "TextMessage", "decode",
    "decode_payload", "encode",
]
