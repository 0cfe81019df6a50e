"""Profiles across machines (``hosts:``, ``security:``): the shipped one loads and says who connects where;
inconsistent ones are refused with the file and the line; a supervisor runs its own host's share."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from htmpc_stack.profile import ProfileError, derive_profile, load_profile
from htmpc_stack.profile_recorder import recording_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.supervisor import Supervisor
from stack_cli.main import main
from stackbase.errors import ConfigError

HIL_HOSTS = packaged_profile("hil-hosts")

BASE = """\
robot: mm1
groups: [[r1, r2], [a], [b]]
processes:
  r1: {module: htmpc_stack.router}
  r2: {module: htmpc_stack.router}
  a: {module: x}
  b: {module: y}
hosts:
  one:
    router: [tcp/10.9.0.1:7447, tcp/127.0.0.1:7447]
    processes: [r1, a]
  two:
    router: [tcp/127.0.0.1:7447]
    connect: [one]
    processes: [r2, b]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "p.yaml"
    path.write_text(text)
    return path


def test_the_three_host_profile_places_every_process_and_links_the_routers_to_the_robots() -> None:
    profile = load_profile(HIL_HOSTS)
    assert profile.router is None and profile.client_mode and profile.security is None
    assert {h: profile.host_of(h) for h in ("ur10", "htmpc", "mocap")} == {"ur10": "robot", "htmpc": "compute",
                                                                            "mocap": "operator"}
    assert profile.declared_hosts == ("10.21.0.1",)
    node = json.loads(profile.session("htmpc").to_json5())
    assert node["mode"] == "client" and node["connect"]["endpoints"] == ["tcp/127.0.0.1:7447"]  # its own router
    robot = json.loads(profile.router_session("router_robot").to_json5())
    compute = json.loads(profile.router_session("router_compute").to_json5())
    assert robot["listen"]["endpoints"] == ["tcp/10.21.0.1:7447", "tcp/127.0.0.1:7447"] and not robot["connect"][
        "endpoints"]
    assert compute["listen"]["endpoints"] == ["tcp/127.0.0.1:7447"]
    assert compute["connect"]["endpoints"] == ["tcp/10.21.0.1:7447"]
    for doc in (node, robot, compute):
        assert doc["scouting"]["multicast"] == {"enabled": False}


def test_the_shipped_one_host_profiles_keep_the_peer_topology() -> None:
    for name in ("sim", "lockstep", "hil"):
        profile = load_profile(packaged_profile(name))
        assert not profile.client_mode and profile.hosts == {}
        assert json.loads(profile.session("htmpc").to_json5())["mode"] == "peer"


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("processes: [r2, b]", "processes: [r2, b, a]", r"p.yaml:\d+: hosts.two.processes\[2\]: 'a' is on two hosts"),
        ("processes: [r2, b]", "processes: [r2]", r"p.yaml:\d+: hosts: \['b'\] on no host"),
        ("connect: [one]", "connect: [three]",
         r"p.yaml:14: hosts.two.connect\[0\]: unknown host 'three'; hosts: \['one', 'two'\]"),
        ("connect: [one]", "connect: [two]", r"hosts.two.connect\[0\]: host 'two' connects to itself"),
        ("router: [tcp/127.0.0.1:7447]\n", "router: [tcp/127.0.0.1:7447, tcp/10.9.0.1:7448]\n",
         r"p.yaml:13: hosts.two.router\[1\]: 'tcp/10.9.0.1:7448': 10.9.0.1 is host one's address, not two's"),
        ("connect: [one]", "connect: [{host: one, via: tcp/10.9.0.2:7447}]",
         r"hosts.two.connect\[0\]: via: endpoint 'tcp/10.9.0.2:7447': host must be .* declared .*10.9.0.1"),
        ("connect: [one]", "connect: [{host: one, via: tcp/10.9.0.1:7999}]",
         r"via 'tcp/10.9.0.1:7999' is not one of host one's endpoints \(tcp/10.9.0.1:7447\)"),
        ("router: [tcp/10.9.0.1:7447, tcp/127.0.0.1:7447]", "router: [tcp/10.9.0.1:7447]",
         r"p.yaml:10: hosts.one.router: host one's router needs a loopback endpoint"),
        ("router: [tcp/10.9.0.1:7447, tcp/127.0.0.1:7447]", "router: [tcp/127.0.0.1:7447]",
         r"p.yaml:14: hosts.two.connect\[0\]: host one's router listens on loopback only"),
        ("    connect: [one]\n", "", r"p.yaml:\d+: hosts: \['two'\] not connected to the others"),
        ("processes: [r2, b]", "processes: [b, r2, r1]", r"'r1' is on two hosts"),
        ("  r2: {module: htmpc_stack.router}", "  r2: {module: z}",
         r"hosts.two.processes: host 'two' runs 0 routers"),
        ("router: [tcp/127.0.0.1:7447]\n", "router: [tls/127.0.0.1:7447]\n",
         r"hosts.two.router\[0\]: 'tls/127.0.0.1:7447': no security:; expected tcp/<host>:<port>"),
        ("router: [tcp/127.0.0.1:7447]\n", "router: [tcp/127.0.0.1:0]\n", r"a router needs a fixed port"),
        ("robot: mm1\n", "robot: mm1\nrouter: tcp/127.0.0.1:7447\n",
         r"p.yaml:2: router: with hosts:, each host's router has its own endpoints"),
        ("  two:\n", "  Two:\n", r"hosts: invalid host name 'Two'"),
        ("    connect: [one]\n", "    connect: [one]\n    switch: x\n", r"hosts.two.switch: unknown keys \['switch'\]"),
        ("router: [tcp/127.0.0.1:7447]\n", "router: [tcp/127.0.0.1:7447, tcp/127.0.0.1:7447]\n",
         r"hosts.two.router: \['tcp/127.0.0.1:7447'\] listed twice"),
        ("    router: [tcp/10.9.0.1:7447, tcp/127.0.0.1:7447]\n",
         "    router: [tcp/<the robot's LAN address>:7447, tcp/127.0.0.1:7447]\n",
         r"1 placeholder to fill in .*\n  .*p.yaml:10: hosts.one.router\[0\]: tcp/<the robot's LAN address>:7447"),
    ],
)
def test_inconsistent_hosts_are_refused_with_the_file_and_the_line(tmp_path: Path, old: str, new: str,
                                                                    message: str) -> None:
    assert BASE.count(old) >= 1, old
    path = write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(ProfileError, match=message):
        load_profile(path)


def test_the_profile_as_written_is_consistent(tmp_path: Path) -> None:
    profile = load_profile(write(tmp_path, BASE))
    assert profile.host_of("b") == "two" and profile.routers("two") == ["r2"]


def test_a_session_dials_only_the_addresses_the_hosts_declare(tmp_path: Path) -> None:
    profile = load_profile(write(tmp_path, BASE))
    assert profile.session("b").declared_hosts == ("10.9.0.1",)
    with pytest.raises(ConfigError, match="declared in the profile's hosts: section"):
        type(profile.session("b"))(mode="client", connect=("tcp/10.9.0.9:7447",),
                                   declared_hosts=profile.declared_hosts)


def test_security_wants_tls_on_every_link_and_the_certificates_folder(tmp_path: Path) -> None:
    text = BASE.replace("tcp/", "tls/") + "security: {certs: /tmp/none}\n"
    raw = yaml.safe_load(text)
    assert raw["hosts"]["one"]["router"][0] == "tls/10.9.0.1:7447"
    with pytest.raises(ProfileError, match=r"p.yaml:10: hosts.one.router\[0\]: 'tcp/10.9.0.1:7447': security: is on"):
        load_profile(write(tmp_path, BASE + "security: {certs: /tmp/none}\n"))
    with pytest.raises(ProfileError, match=r"p.yaml:\d+: security.certs: expected the folder"):
        load_profile(write(tmp_path, BASE.replace("tcp/", "tls/") + "security: {certs: ''}\n"))
    with pytest.raises(ProfileError, match=r"security.key: unknown keys \['key'\]; valid: certs"):
        load_profile(write(tmp_path, BASE.replace("tcp/", "tls/") + "security: {certs: x, key: y}\n"))
    one_host = "robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: []\nprocesses: {}\nsecurity: {certs: x}\n"
    with pytest.raises(ProfileError, match=r"p.yaml:2: router: 'tcp/127.0.0.1:7447': security: is on"):
        load_profile(write(tmp_path, one_host))


def test_a_host_is_named_where_the_profile_has_several(tmp_path: Path) -> None:
    profile = load_profile(HIL_HOSTS)
    with pytest.raises(ProfileError, match=r"runs on several hosts \(robot, compute, operator\): say which"):
        Supervisor(profile, tmp_path / "logs")
    with pytest.raises(ProfileError, match=r"no host 'laptop'; hosts: \['compute', 'operator', 'robot'\]"):
        Supervisor(profile, tmp_path / "logs", host="laptop")
    with pytest.raises(ProfileError, match="it has no hosts: section"):
        Supervisor(load_profile(packaged_profile("sim")), tmp_path / "logs", host="robot")
    assert main(["up", "--profile", str(HIL_HOSTS), "--log-dir", str(tmp_path / "logs")]) == 2


def test_each_host_runs_its_share_and_waits_for_the_others_in_group_order(tmp_path: Path) -> None:
    profile = load_profile(HIL_HOSTS)
    robot = Supervisor(profile, tmp_path / "robot", host="robot")
    compute = Supervisor(profile, tmp_path / "compute", host="compute")
    operator = Supervisor(profile, tmp_path / "operator", host="operator", await_all_groups=True)
    assert set(robot.processes) == {"router_robot", "simplant", "ur_emulator", "ridgeback_emulator", "ur10",
                                    "ridgeback"}
    assert robot.groups == profile.groups[:5]  # up to its drivers' group: the controller's is not its to wait for
    assert compute.groups == profile.groups and operator.groups == profile.groups
    assert robot._remote(profile.groups[4]) == ["mocap"]  # the operator's bridge, awaited by its token
    assert compute._remote(profile.groups[1]) == []  # its own recorder
    assert robot._remote(profile.groups[1]) == []  # another host's recorder is optional: never awaited


def test_the_recorder_of_a_multi_host_profile_is_declared(tmp_path: Path) -> None:
    profile = load_profile(HIL_HOSTS)
    without = recording_profile(profile, record=False)
    assert "recorder" not in without.processes and "recorder" not in without.hosts["compute"].processes
    raw = yaml.safe_load(HIL_HOSTS.read_text())
    del raw["processes"]["recorder"]
    raw["groups"] = [g for g in raw["groups"] if g != ["recorder"]]
    raw["hosts"]["compute"]["processes"].remove("recorder")
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ProfileError, match="the recorder is declared in the profile"):
        recording_profile(load_profile(path), record=True)


def test_derived_profiles_keep_the_hosts_and_drop_processes_from_them(tmp_path: Path) -> None:
    profile = derive_profile(HIL_HOSTS, tmp_path / "p.yaml", drop=("recorder",))
    assert "recorder" not in profile.processes and "recorder" not in profile.hosts["compute"].processes


def test_with_security_each_process_has_its_roles_certificate_and_each_router_the_access_control(
        tmp_path: Path) -> None:
    profile = derive_profile(HIL_HOSTS, tmp_path / "p.yaml", tls_certs=tmp_path / "certs")
    assert profile.security is not None and profile.router_endpoint("compute") == "tls/127.0.0.1:7447"
    certificate = {name: profile.session(name).tls.certificate.name  # type: ignore[union-attr]
                   for name in ("ur10", "simplant", "ur_emulator", "mocap", "htmpc", "planner", "recorder")}
    assert certificate == {"ur10": "driver.pem", "simplant": "plant.pem", "ur_emulator": "plant.pem",
                           "mocap": "mocap.pem", "htmpc": "controller.pem", "planner": "planner.pem",
                           "recorder": "recorder.pem"}
    assert profile.tool_session("operator").tls.certificate.name == "operator.pem"  # type: ignore[union-attr]
    router = profile.router_session("router_compute")
    assert router.tls is not None and router.tls.certificate.name == "router-compute.pem"
    assert router.connect == ("tls/10.21.0.1:7447",)
    acl = router.access_control
    assert acl is not None and acl["default_permission"] == "deny"
    routers = next(s for s in acl["subjects"] if s["id"] == "routers")["cert_common_names"]
    assert set(routers) >= {"router-robot", "router-compute", "router-operator"}
    assert router.low_pass_filter  # each key's payload cap, on the router
    doc = json.loads(router.to_json5())
    assert doc["access_control"]["enabled"] is True and doc["transport"]["link"]["tls"]["enable_mtls"] is True


def test_a_process_role_can_be_set_and_an_unknown_one_is_refused(tmp_path: Path) -> None:
    raw = yaml.safe_load(HIL_HOSTS.read_text())
    raw["processes"]["mocap_emulator"]["role"] = "mocap"
    path = tmp_path / "src.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    profile = derive_profile(path, tmp_path / "p.yaml", tls_certs=tmp_path / "certs")
    assert profile.session("mocap_emulator").tls.certificate.name == "mocap.pem"  # type: ignore[union-attr]
    raw["processes"]["mocap_emulator"]["role"] = "admin"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    with pytest.raises(ProfileError, match=r"src.yaml:\d+: processes.mocap_emulator.role: role 'admin': expected one "
                                           r"of driver, controller"):
        load_profile(path)
    raw["processes"]["mocap_emulator"].pop("role")
    raw["processes"]["mocap_emulator"]["module"] = "my.emulator"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    with pytest.raises(ProfileError, match=r"processes.mocap_emulator: .*no role for module 'my.emulator'"):
        derive_profile(path, tmp_path / "p.yaml", tls_certs=tmp_path / "certs")
