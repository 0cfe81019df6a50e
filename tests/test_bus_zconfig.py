"""Zenoh configuration policy of htmpc_stack.zconfig (no session is opened here)."""

import json

import pytest
import zenoh

from htmpc_stack.zconfig import (
    DEFAULT_ROUTER_ENDPOINT,
    SessionConfig,
    loopback_endpoint,
    open_session,
    peer_config,
    router_config,
)
from mm_description.errors import ConfigError


def test_defaults_are_loopback_without_multicast() -> None:
    router = json.loads(router_config().to_json5())
    peer = json.loads(peer_config().to_json5())
    assert router["mode"] == "router" and router["listen"]["endpoints"] == [DEFAULT_ROUTER_ENDPOINT]
    assert peer["mode"] == "peer" and peer["connect"]["endpoints"] == [DEFAULT_ROUTER_ENDPOINT]
    assert peer["listen"]["endpoints"] == ["tcp/127.0.0.1:0"]
    for doc in (router, peer):
        assert doc["scouting"] == {"multicast": {"enabled": False}, "gossip": {"enabled": True}}
        assert "transport" not in doc


def test_zenoh_reads_the_policy_back() -> None:
    config = peer_config([loopback_endpoint(7500)], listen=(), lease_ms=1500, scouting_delay_ms=0).to_zenoh()

    def read(path: str) -> object:
        return json.loads(config.get_json(path))

    assert read("scouting/multicast/enabled") is False
    assert read("connect/endpoints") == ["tcp/127.0.0.1:7500"]
    assert read("listen/endpoints") == []  # explicit: not Zenoh's all-interfaces default
    assert read("transport/link/tx/lease") == 1500
    assert read("scouting/delay") == 0


@pytest.mark.parametrize(
    "endpoint",
    ["tcp/192.168.1.10:7447", "tcp/0.0.0.0:7447", "tcp/localhost:7447", "tcp/[::1]:7447", "tcp/[::]:7447"],
)
def test_non_loopback_hosts_need_explicit_permission(endpoint: str) -> None:
    with pytest.raises(ConfigError, match="allow_non_loopback=True"):
        peer_config([endpoint])
    assert peer_config([endpoint], allow_non_loopback=True).connect == (endpoint,)


@pytest.mark.parametrize(
    "endpoint", ["udp/127.0.0.1:7447", "tcp/127.0.0.1", "127.0.0.1:7447", "tcp/127.0.0.1:70000", "tcp/127.0.0.1:0"]
)
def test_malformed_connect_endpoints_are_rejected(endpoint: str) -> None:
    with pytest.raises(ConfigError, match="endpoint"):
        peer_config([endpoint])


def test_other_mistakes_are_rejected() -> None:
    with pytest.raises(ConfigError, match="sequence of endpoints"):
        peer_config(DEFAULT_ROUTER_ENDPOINT)
    with pytest.raises(ConfigError, match="router needs"):
        router_config([])
    with pytest.raises(ConfigError, match="at least one"):
        peer_config([], listen=[])
    with pytest.raises(ConfigError, match="lease_ms"):
        peer_config(lease_ms=0)
    with pytest.raises(ConfigError, match="scouting_delay_ms"):
        router_config(scouting_delay_ms=-1)
    with pytest.raises(ConfigError, match="mode 'client': expected one of 'router', 'peer'"):
        SessionConfig(mode="client", connect=(DEFAULT_ROUTER_ENDPOINT,))  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="lease_ms 1.5: expected an integer >= 1"):
        peer_config(lease_ms=1.5)  # type: ignore[arg-type]
    assert router_config([loopback_endpoint(0)]).listen == ("tcp/127.0.0.1:0",)


def test_the_loopback_policy_is_relaxed_only_by_a_real_true() -> None:
    with pytest.raises(ConfigError, match="allow_non_loopback 'false': expected true or false"):
        peer_config(["tcp/192.168.1.10:7447"], allow_non_loopback="false")  # type: ignore[arg-type]


def test_open_session_refuses_a_raw_zenoh_config() -> None:
    with pytest.raises(ConfigError, match="SessionConfig"):
        open_session(zenoh.Config())  # type: ignore[arg-type]
