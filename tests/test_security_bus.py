"""The secured bus on one host over loopback: a Zenoh router with TLS (mutual authentication) and the access
control generated from the key registry, client sessions with the certificates of ``make_certs`` (issue 21).

The router is started here (mode router, listening on ``tls/localhost:PORT``; its certificate names localhost
and 127.0.0.1), with ``access_control(...)`` and ``payload_filters(...)``. Each check streams the right role's
puts and the wrong role's side by side and waits for the right role's to arrive: the wrong role's, sent as
often, must not have.

Every session is configured by :mod:`htmpc_stack.zconfig`, as the stack's are (multicast scouting off, explicit
endpoints), the intruders' too: a session without a certificate, one with a foreign CA's.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from helpers import free_port, wait_until

from htmpc_stack.keys import (
    CONTROLLER,
    DRIVER,
    MOCAP,
    OPERATOR,
    PLANNER,
    RECORDER,
    ROLES,
    ROUTER,
    ZENOH_MAX_MESSAGE_BYTES,
    Keys,
)
from htmpc_stack.security.acl import access_control, payload_filters, role_of
from htmpc_stack.security.certs import make_certs
from htmpc_stack.zconfig import TlsFiles, client_config, loopback_endpoint, open_session, router_config

pytestmark = pytest.mark.realtime

KEYS = Keys("mm1")
PROBE = f"{KEYS.root}/probe"  # a key outside the layout: no cap, no rule


class Bus:
    """A secured router on loopback and a way to open a client of any role."""

    def __init__(self, certs: Path, endpoint: str) -> None:
        self.certs, self.endpoint = certs, endpoint
        self._sessions: list[zenoh.Session] = []
        self.router = open_session(router_config(
            (endpoint,), declared_hosts=("localhost",), tls=TlsFiles.of(certs, ROUTER),
            access_control=access_control("mm1", routers=["local"]), low_pass_filter=payload_filters("mm1")))

    def client(self, role: str | None, *, tls: TlsFiles | None = None) -> zenoh.Session:
        """A client of ``role``'s certificate; ``role`` None: the CA alone (no certificate of its own)."""
        files = tls if tls is not None else TlsFiles.of(self.certs, role) if role else TlsFiles(self.certs / "ca.pem")
        session = open_session(client_config((self.endpoint,), declared_hosts=("localhost",), tls=files))
        self._sessions.append(session)
        return session

    def close(self) -> None:
        for session in self._sessions:
            session.close()
        self.router.close()


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("certs")
    make_certs(out, {"local": ["localhost"]})
    return out


@pytest.fixture(scope="module")
def bus(certs: Path) -> Iterator[Bus]:
    bus = Bus(certs, f"tls/localhost:{free_port()}")  # the router's certificate names localhost
    try:
        yield bus
    finally:
        bus.close()


class Received:
    """The attachments (the sender's role) of every sample on one key, from Zenoh's thread."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self.roles: list[str] = []
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(key, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.roles.append("" if sample.attachment is None else sample.attachment.to_bytes().decode())

    def count(self, role: str) -> int:
        with self._lock:
            return self.roles.count(role)


def _side_by_side(bus: Bus, key: str, subscriber_role: str, right: str, wrong: tuple[str, ...],
                  payload: bytes = b'{"probe":1}') -> Received:
    """Stream ``key`` from the ``right`` role and each ``wrong`` one at the same rate until the subscriber (of
    ``subscriber_role``) has 20 of the right role's; return what it received."""
    received = Received(bus.client(subscriber_role), key)
    senders = {role: bus.client(role) for role in (right, *wrong)}

    def put_all() -> None:
        for role, session in senders.items():
            session.put(key, payload, attachment=role.encode())
        time.sleep(0.01)

    wait_until(lambda: received.count(right) >= 20, f"20 puts of the {right} on {key}", timeout_s=20.0,
               retry=put_all)
    return received


def test_a_session_without_a_certificate_or_with_a_foreign_one_cannot_connect(bus: Bus, tmp_path: Path) -> None:
    with pytest.raises(zenoh.ZError):
        bus.client(None)  # trusts the CA, shows no certificate: mutual authentication refuses it
    foreign = tmp_path / "foreign"
    make_certs(foreign)  # another CA: a valid-looking controller certificate the bus never issued
    with pytest.raises(zenoh.ZError):
        bus.client(None, tls=TlsFiles(bus.certs / "ca.pem", foreign / "controller.pem", foreign / "controller.key"))


@pytest.mark.parametrize(("key", "subscriber", "right"), [
    (KEYS.cmd_arm_joint_velocity, DRIVER, CONTROLLER),
    (KEYS.cmd_base_twist, DRIVER, CONTROLLER),
    (KEYS.state_arm_joints, CONTROLLER, DRIVER),
    (KEYS.state_base_odom, CONTROLLER, DRIVER),
    (KEYS.state_base_pose, CONTROLLER, MOCAP),
    (KEYS.mocap_body("person_1"), PLANNER, MOCAP),
    (KEYS.plan_tasks, CONTROLLER, PLANNER),
])
def test_the_wrong_role_cannot_command_forge_a_state_or_a_mocap_sample_or_publish_a_plan(
        bus: Bus, key: str, subscriber: str, right: str) -> None:
    received = _side_by_side(bus, key, subscriber, right, wrong=(OPERATOR, RECORDER))
    assert received.count(OPERATOR) == received.count(RECORDER) == 0, received.roles[-10:]


def test_only_the_operator_sends_plan_commands_and_it_hears_that_its_listener_is_there(bus: Bus) -> None:
    received = _side_by_side(bus, KEYS.plan_command, DRIVER, OPERATOR, wrong=(CONTROLLER, RECORDER, MOCAP))
    assert received.count(CONTROLLER) == received.count(RECORDER) == received.count(MOCAP) == 0
    publisher = bus.client(OPERATOR).declare_publisher(KEYS.plan_command)  # htmpc-stack plan waits for a listener
    status = publisher.matching_status
    wait_until(lambda: bool(getattr(publisher.matching_status, "matching", status)), "a matching subscriber")


def test_the_recorder_receives_everything_and_the_supervisor_sees_the_tokens(bus: Bus) -> None:
    everything = Received(bus.client(RECORDER), KEYS.everything)
    controller = bus.client(CONTROLLER)
    wait_until(lambda: everything.count(CONTROLLER) >= 3, "the recorder to receive the controller's commands",
               retry=lambda: (controller.put(KEYS.cmd_base_twist, b"{}", attachment=b"controller"),
                              time.sleep(0.01)))
    driver = bus.client(DRIVER)
    token = driver.liveliness().declare_token(KEYS.alive("ur10", "r1"))
    operator = bus.client(OPERATOR)

    def seen() -> bool:
        replies = operator.liveliness().get(KEYS.run_alive("r1"), timeout=1.0)
        return any(r.ok is not None and str(r.ok.key_expr) == KEYS.alive("ur10", "r1") for r in replies)

    wait_until(seen, "the driver's token seen by the operator", timeout_s=15.0)
    token.undeclare()


def test_the_router_drops_a_payload_above_its_keys_cap(bus: Bus) -> None:
    """The key's cap from KEY_RULES, on the router (Zenoh's low_pass_filter): even the right role's 100 kB
    command never reaches the driver; its normal commands do."""
    received = Received(bus.client(DRIVER), KEYS.cmd_base_twist)
    controller = bus.client(CONTROLLER)

    def put_both() -> None:
        controller.put(KEYS.cmd_base_twist, b"x" * 100_000, attachment=b"huge")
        controller.put(KEYS.cmd_base_twist, b"{}", attachment=b"controller")
        time.sleep(0.01)

    wait_until(lambda: received.count("controller") >= 20, "the controller's commands", retry=put_both)
    assert received.count("huge") == 0


def test_zenohs_receive_limit_drops_a_5_mb_message_without_closing_the_link() -> None:
    """The figure for ``transport/link/rx/max_message_size`` (ZENOH_MAX_MESSAGE_BYTES), with shared memory off
    (on one host Zenoh otherwise hands a large payload over in shared memory, unfragmented, past the limit)."""
    endpoint = loopback_endpoint(free_port())
    router = open_session(router_config((endpoint,)))  # zconfig sets the limit and turns shared memory off
    sessions = [open_session(client_config((endpoint,))) for _ in range(2)]
    try:
        sizes: list[int] = []
        sessions[1].declare_subscriber(PROBE, lambda s: sizes.append(len(s.payload)))

        def put_both() -> None:
            sessions[0].put(PROBE, b"x" * 5_000_000)
            sessions[0].put(PROBE, b"x" * 1_000)
            time.sleep(0.05)

        wait_until(lambda: sizes.count(1_000) >= 3, "the small messages after the large ones", retry=put_both)
        assert 5_000_000 not in sizes and 5_000_000 > ZENOH_MAX_MESSAGE_BYTES
    finally:
        for session in sessions:
            session.close()
        router.close()


def test_access_control_covers_every_role_and_denies_by_default() -> None:
    block = access_control("mm1", routers=["robot", "compute"])
    assert block["enabled"] is True and block["default_permission"] == "deny"
    subjects = {s["id"]: s["cert_common_names"] for s in block["subjects"]}
    assert subjects["routers"] == ["router", "router-robot", "router-compute"]
    assert {cn for names in subjects.values() for cn in names} >= set(ROLES)
    rules = {r["id"]: r for r in block["rules"]}
    puts = {role: rules.get(f"{role}-put-ingress", {"key_exprs": []})["key_exprs"] for role in ROLES}
    assert KEYS.cmd_base_twist in puts[CONTROLLER] and KEYS.cmd_base_twist not in puts[DRIVER]
    assert puts[RECORDER] == [f"{KEYS.root}/status/*"]  # the recorder puts nothing but its status
    nodes = {"ur10": DRIVER, "htmpc": CONTROLLER, "recorder": RECORDER}
    per_node = access_control("mm1", nodes=nodes)
    recorder_puts = next(r for r in per_node["rules"] if r["id"] == "recorder-put-ingress")["key_exprs"]
    assert recorder_puts == [KEYS.status("recorder")]


def test_each_process_has_a_role_from_its_module() -> None:
    from htmpc_stack.profile import load_profile

    roles = {name: role_of(spec) for name, spec in load_profile("hil").processes.items()}
    assert roles["htmpc"] == CONTROLLER and roles["ur10"] == roles["ridgeback"] == DRIVER
    assert roles["router"] == ROUTER and roles["mocap"] == MOCAP and roles["planner"] == PLANNER
    assert all(role == "plant" for name, role in roles.items() if "emulator" in name or name == "simplant")
