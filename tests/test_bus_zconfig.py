"""Zenoh configuration policy of htmpc_stack.zconfig (no session is opened here)."""

import json

import pytest
import zenoh

from htmpc_stack.keys import ZENOH_MAX_MESSAGE_BYTES
from htmpc_stack.zconfig import (
    DEFAULT_ROUTER_ENDPOINT,
    SessionConfig,
    TlsFiles,
    client_config,
    loopback_endpoint,
    open_session,
    peer_config,
    router_config,
)
from stackbase.errors import ConfigError


def test_defaults_are_loopback_without_multicast() -> None:
    router = json.loads(router_config().to_json5())
    peer = json.loads(peer_config().to_json5())
    assert router["mode"] == "router" and router["listen"]["endpoints"] == [DEFAULT_ROUTER_ENDPOINT]
    assert peer["mode"] == "peer" and peer["connect"]["endpoints"] == [DEFAULT_ROUTER_ENDPOINT]
    assert peer["listen"]["endpoints"] == ["tcp/127.0.0.1:0"]
    for doc in (router, peer):
        assert doc["scouting"] == {"multicast": {"enabled": False}, "gossip": {"enabled": True}}
        assert doc["transport"] == {"link": {"rx": {"max_message_size": ZENOH_MAX_MESSAGE_BYTES}},
                                    "shared_memory": {"enabled": False}}  # docs/SECURITY.md: Zenoh's limit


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
def test_non_loopback_hosts_need_to_be_declared(endpoint: str) -> None:
    with pytest.raises(ConfigError, match="declared in the profile's hosts: section"):
        peer_config([endpoint])
    host = endpoint.removeprefix("tcp/").rpartition(":")[0].strip("[]")
    assert peer_config([endpoint], declared_hosts=(host,)).connect == (endpoint,)
    with pytest.raises(ConfigError, match=r"declared in the profile's hosts: section \(declared: 10.0.0.1\)"):
        client_config([endpoint], declared_hosts=("10.0.0.1",))  # another machine's address is no permission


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
    with pytest.raises(ConfigError, match="mode 'server': expected one of 'router', 'peer', 'client'"):
        SessionConfig(mode="server", connect=(DEFAULT_ROUTER_ENDPOINT,))  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="lease_ms 1.5: expected an integer >= 1"):
        peer_config(lease_ms=1.5)  # type: ignore[arg-type]
    assert router_config([loopback_endpoint(0)]).listen == ("tcp/127.0.0.1:0",)


def test_the_loopback_policy_is_relaxed_only_by_named_hosts() -> None:
    with pytest.raises(ConfigError, match="declared_hosts '192.168.1.10': expected a sequence of host names"):
        peer_config(["tcp/192.168.1.10:7447"], declared_hosts="192.168.1.10")


def test_a_client_connects_to_its_router_and_listens_nowhere() -> None:
    doc = json.loads(client_config([loopback_endpoint(7600)], lease_ms=2000).to_json5())
    assert doc["mode"] == "client" and doc["connect"]["endpoints"] == ["tcp/127.0.0.1:7600"]
    assert doc["listen"]["endpoints"] == [] and doc["scouting"]["multicast"] == {"enabled": False}
    with pytest.raises(ConfigError, match="a client connects to its router"):
        SessionConfig(mode="client", connect=(loopback_endpoint(7600),), listen=(loopback_endpoint(0),))
    with pytest.raises(ConfigError, match="a client connects to its router"):
        client_config([])


def test_tls_sessions_use_tls_endpoints_and_name_their_files(tmp_path) -> None:
    files = TlsFiles(tmp_path / "ca.pem", tmp_path / "router-robot.pem", tmp_path / "router-robot.key")
    acl = {"enabled": True, "default_permission": "deny", "rules": [], "subjects": [], "policies": []}
    router = json.loads(router_config([loopback_endpoint(7601, "tls"), "tls/10.0.0.1:7601"],
                                      connect=["tls/10.0.0.2:7601"], declared_hosts=("10.0.0.1", "10.0.0.2"),
                                      tls=files, access_control=acl).to_json5())
    assert router["transport"]["link"]["tls"] == {
        "root_ca_certificate": str(tmp_path / "ca.pem"), "enable_mtls": True, "verify_name_on_connect": True,
        "close_link_on_expiration": True,
        "connect_certificate": str(files.certificate), "connect_private_key": str(files.private_key),
        "listen_certificate": str(files.certificate), "listen_private_key": str(files.private_key)}
    assert router["access_control"] == acl and router["connect"]["endpoints"] == ["tls/10.0.0.2:7601"]
    client = json.loads(client_config([loopback_endpoint(7601, "tls")], tls=files).to_json5())
    assert "listen_certificate" not in client["transport"]["link"]["tls"]  # a client only connects
    bare = json.loads(client_config([loopback_endpoint(7601, "tls")], tls=TlsFiles(tmp_path / "ca.pem")).to_json5())
    assert bare["transport"]["link"]["tls"]["enable_mtls"] is False and "connect_certificate" not in bare[
        "transport"]["link"]["tls"]
    with pytest.raises(ConfigError, match="every endpoint must be tls"):
        client_config([loopback_endpoint(7601)], tls=files)  # no plain TCP link beside TLS
    with pytest.raises(ConfigError, match="every endpoint must be tcp"):
        client_config([loopback_endpoint(7601, "tls")])
    with pytest.raises(ConfigError, match="only a router enforces access control"):
        SessionConfig(mode="client", connect=(loopback_endpoint(7601, "tls"),), tls=files, access_control=acl)
    with pytest.raises(ConfigError, match="needs its private key"):
        TlsFiles(tmp_path / "ca.pem", tmp_path / "x.pem")
    with pytest.raises(ConfigError, match=r"TLS: missing .*ca.pem.*htmpc-stack certs"):
        open_session(client_config([loopback_endpoint(7601, "tls")], tls=files))


def test_open_session_refuses_a_raw_zenoh_config() -> None:
    with pytest.raises(ConfigError, match="SessionConfig"):
        open_session(zenoh.Config())  # type: ignore[arg-type]
