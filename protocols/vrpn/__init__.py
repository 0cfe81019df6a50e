"""VRPN (Virtual-Reality Peripheral Network), as spoken by motion-capture servers (Vicon Tracker, Motive).

A pure codec: :mod:`protocols.vrpn.wire` holds the cookie, the message framing, the system messages (sender and
type descriptions, the UDP lob), the tracker report, and :class:`~protocols.vrpn.wire.VrpnDecoder`, a streaming
decoder (bytes in, messages out). Facts from vrpn/vrpn (vrpn_Connection.C, vrpn_Tracker.C, vrpn_BaseClass.C) and
vrpn/vrpn-rs Protocol.md; see docs/MOCAP_VRPN.md.
"""

from protocols.vrpn.errors import VrpnProtocolError
from protocols.vrpn.wire import (
    ALIGN,
    CONNECTION_TYPES,
    CONTROL_SENDER,
    COOKIE_SIZE,
    DEFAULT_PORT,
    DISCONNECT_MESSAGE,
    HEADER_SIZE,
    LOG_DESCRIPTION,
    MAGIC,
    MAX_MESSAGE,
    NAME_LENGTH,
    PING,
    PONG,
    POS_QUAT,
    SENDER_DESCRIPTION,
    SYSTEM_TYPES,
    TYPE_DESCRIPTION,
    UDP_DESCRIPTION,
    Cookie,
    NameTable,
    TrackerPose,
    VrpnDecoder,
    VrpnMessage,
    decode_cookie,
    decode_description,
    decode_lob,
    decode_pos_quat,
    encode_cookie,
    encode_description,
    encode_lob,
    encode_message,
    encode_pos_quat,
    padded,
    stamp,
)

__all__ = [
    "ALIGN", "CONNECTION_TYPES", "CONTROL_SENDER", "COOKIE_SIZE", "DEFAULT_PORT", "DISCONNECT_MESSAGE",
    "HEADER_SIZE", "LOG_DESCRIPTION", "MAGIC", "MAX_MESSAGE", "NAME_LENGTH", "PING", "PONG", "POS_QUAT",
    "SENDER_DESCRIPTION", "SYSTEM_TYPES", "TYPE_DESCRIPTION", "UDP_DESCRIPTION", "Cookie", "NameTable",
    "TrackerPose", "VrpnDecoder", "VrpnMessage", "VrpnProtocolError", "decode_cookie", "decode_description",
    "decode_lob",
    "decode_pos_quat", "encode_cookie", "encode_description", "encode_lob", "encode_message", "encode_pos_quat",
    "padded", "stamp",
]
