"""Live view (recordings/live_view.py): the Foxglove WebSocket server on loopback, seen by a WebSocket client:
serverInfo, the advertised channels and a binary message data frame for a logged message."""

from __future__ import annotations

import asyncio
import json
import struct

import pytest
import websockets
from recording_files import KEYS, T0, arm

from htmpc_stack.messages import ArmJointState, schema_json
from recordings.live_view import LiveView
from stackbase.errors import ConfigError

SUBPROTOCOL = "foxglove.sdk.v1"
"""The subprotocol of foxglove-sdk 0.30 (it refuses the older "foxglove.websocket.v1" with HTTP 400)."""
MESSAGE_DATA = 0x01
"""Binary opcode of a message data frame: u8 opcode, u32 subscription id, u64 log time [ns], payload."""


async def _client(view: LiveView, payload: bytes) -> tuple[dict, dict, bytes]:
    uri = f"ws://127.0.0.1:{view.port}"
    async with websockets.connect(uri, subprotocols=[SUBPROTOCOL], open_timeout=30) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        info = advertise = None
        while info is None or advertise is None:
            message = json.loads(await asyncio.wait_for(ws.recv(), 30))
            if message["op"] == "serverInfo":
                info = message
            elif message["op"] == "advertise":
                advertise = message
        channel = next(c for c in advertise["channels"] if c["topic"] == KEYS.state_arm_joints)
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channel["id"]}]}))
        deadline = asyncio.get_running_loop().time() + 30
        while True:  # log until the subscription is in place and a frame comes back
            view.log(KEYS.state_arm_joints, payload, T0)
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.2)
            except TimeoutError:
                assert asyncio.get_running_loop().time() < deadline, "no message data frame"
                continue
            if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                return info, advertise, frame


def test_a_client_sees_the_channels_and_the_logged_messages():
    view = LiveView(port=0)
    try:
        view.add_channel(KEYS.state_arm_joints, "ArmJointState", "jsonschema", schema_json(ArmJointState))
        view.add_channel(KEYS.cmd_base_twist, "BaseTwistCommand", "jsonschema", b'{"type":"object"}')
        payload = arm(T0).encode()
        info, advertise, frame = asyncio.run(_client(view, payload))
    finally:
        view.close()
    assert info["name"] == "htmpc-stack"
    topics = {c["topic"]: c for c in advertise["channels"]}
    assert set(topics) == {KEYS.state_arm_joints, KEYS.cmd_base_twist}
    arm_channel = topics[KEYS.state_arm_joints]
    assert (arm_channel["encoding"], arm_channel["schemaName"], arm_channel["schemaEncoding"]) == \
        ("json", "ArmJointState", "jsonschema")
    assert json.loads(arm_channel["schema"]) == ArmJointState.json_schema()
    subscription, log_time = struct.unpack_from("<IQ", frame, 1)
    assert (subscription, log_time, frame[13:]) == (7, T0, payload)


def test_loopback_only():
    with pytest.raises(ConfigError, match="loopback only"):
        LiveView(host="0.0.0.0", port=0)
    with pytest.raises(ConfigError, match="loopback only"):
        LiveView(host="192.168.1.10", port=0)


def test_log_needs_a_channel_and_close_is_idempotent():
    view = LiveView(port=0)
    try:
        with pytest.raises(KeyError, match="add_channel first"):
            view.log("nope", b"{}", 0)
    finally:
        view.close()
        view.close()
    view.log("nope", b"{}", 0)  # closed: ignored
