"""Profiles: the shipped ones load; broken files fail with messages naming the problem."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from htmpc_stack.launch import EXIT_CONFIG, EXIT_DEVICE, EXIT_START, node_main
from htmpc_stack.node import NodeConfig
from htmpc_stack.profile import ProfileError, load_profile, node_config
from htmpc_stack.profiles import packaged_profile
from recordings.errors import RecordingError
from simplant.errors import PlantError
from stackbase.checks import Integer, Number, Text
from stackbase.errors import ConfigError, DescriptionError, DeviceError, SettingError, StackError
from stackbase.settings import Group, Settings, setting


@dataclass(frozen=True, kw_only=True)
class ExampleConfig(NodeConfig):
    rate_hz: float = 50.0
    backend: str = "sim"
    gains: tuple[float, ...] = (1.0, 2.0)


def test_sim_profile_loads_and_lists_every_group():
    profile = load_profile(packaged_profile("sim"))
    assert profile.groups[0] == ("router",)
    assert [n for g in profile.groups for n in g][-1] == "planner"
    assert profile.session().to_json5().count("127.0.0.1") >= 1


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("robot: mm1\n", "missing 'router'"),
        ("robot: mm1\nrouter: tcp/10.0.0.1:7447\ngroups: []\nprocesses: {}\n", "127"),
        ("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[x]]\nprocesses: {}\n", "not defined"),
        ("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: []\nprocesses: {a: {}}\n", "missing 'module'"),
        ("robot: Bad Name\nrouter: tcp/127.0.0.1:7447\ngroups: []\nprocesses: {}\n", "robot"),
        ("robot: [unclosed\n", "not valid YAML"),
        ("- just a list\n", "mapping"),
        ("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[a]]\nprocesses: {a: {module: x, nice: -40}}\n",
         r"processes.a: nice -40: expected an integer in \[-20, 19\]"),
        ("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[a]]\nprocesses: {a: {module: x, hardware: 'false'}}\n",
         "processes.a: hardware 'false': expected true or false"),
        ("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[a]]\n"
         "processes: {a: {module: x, restart: {max_restarts: -1}}}\n",
         r"processes.a.restart: max_restarts -1: expected an integer >= 0"),
        ("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[a]]\n"
         "processes: {a: {module: x, restart: {backoff_s: x}}}\n",
         r"processes.a.restart: backoff_s 'x': expected a finite number >= 0 \[s\]"),
        ("robot: mm1\nrouter: tcp/127.0.0.1:7447\nlease_ms: 1.5\ngroups: []\nprocesses: {}\n",
         "lease_ms 1.5: expected an integer >= 500"),
        ("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [a]\nprocesses: {a: {module: x}}\n",
         "groups\\[0\\]: each group is a list of process names"),
    ],
)
def test_broken_profiles_are_rejected_clearly(tmp_path, text, message):
    path = tmp_path / "p.yaml"
    path.write_text(text)
    with pytest.raises(ProfileError, match=message):
        load_profile(path)


def test_node_settings_are_typed_and_unknown_keys_listed(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[n]]\n"
                    "processes: {n: {module: x, settings: {backend: real, gains: [3, 4]}}}\n")
    config = node_config(load_profile(path), "n", ExampleConfig)
    assert config.backend == "real" and config.gains == (3, 4) and config.robot == "mm1"
    path.write_text("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[n]]\n"
                    "processes: {n: {module: x, settings: {bakend: real}}}\n")
    with pytest.raises(ProfileError, match=r"unknown settings \['bakend'\]; valid: .*backend"):
        node_config(load_profile(path), "n", ExampleConfig)


def test_profile_errors_are_configuration_errors(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[n]]\n"
                    "processes: {n: {module: x, settings: {rate_hz: 0}}}\n")
    with pytest.raises(ConfigError, match=r"processes.n.settings: rate_hz 0: expected a number in \(0, 10000\) \[Hz\]"):
        node_config(load_profile(path), "n", ExampleConfig)
    assert issubclass(ProfileError, ConfigError) and issubclass(ProfileError, StackError)


@pytest.mark.parametrize(("error", "status", "words"), [
    (ConfigError("rate_hz 0: bad"), 2, "n: configuration error: rate_hz 0: bad"),
    (ValueError("input recipe refused"), 2, "n: configuration error: input recipe refused"),
    (DeviceError("UR controller not reachable"), 3, "n: device unreachable: UR controller not reachable"),
    (ConnectionRefusedError(111, "Connection refused"), 3, "n: device unreachable: [Errno 111] Connection refused"),
    (PlantError("MuJoCo could not compile the scene"), 4, "n: start-up failed: MuJoCo could not compile the scene"),
    (DescriptionError("the UR10 URDF is not installed"), 5,
     "n: robot description missing: the UR10 URDF is not installed"),
    (RecordingError("trajectory.mcap: not an MCAP file"), 6, "n: bad input: trajectory.mcap: not an MCAP file"),
])
def test_a_start_up_failure_exits_with_its_kinds_status_and_label(tmp_path, capsys, error, status, words):
    path = tmp_path / "p.yaml"
    path.write_text("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[n]]\n"
                    "processes: {n: {module: x, settings: {}}}\n")

    def make_node(config):
        raise error

    assert node_main("example", "n", ExampleConfig, make_node, ["--profile", str(path)]) == status
    assert words in capsys.readouterr().err
    assert (EXIT_CONFIG, EXIT_DEVICE, EXIT_START) == (2, 3, 4)


def test_a_bug_at_start_up_keeps_its_traceback(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[n]]\n"
                    "processes: {n: {module: x, settings: {}}}\n")

    def make_node(config):
        raise KeyError("a bug")

    with pytest.raises(KeyError):
        node_main("example", "n", ExampleConfig, make_node, ["--profile", str(path)])


def test_a_profile_with_placeholders_names_each_one_with_its_line(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[ur10]]\nprocesses:\n  ur10:\n"
                    "    module: drivers.ur10\n    settings:\n      backend: rtde\n"
                    "      host: <UR10 controller address>\n      channels: [can0, <second bus>]\n")
    with pytest.raises(ProfileError) as error:
        load_profile(path)
    text = str(error.value)
    assert "2 placeholders to fill in" in text
    assert f"{path}:9" in text and "<UR10 controller address>" in text
    assert f"{path}:10" in text and "<second bus>" in text
    path.write_text(path.read_text().replace("<UR10 controller address>", "192.168.1.10")
                    .replace("<second bus>", "can1"))
    assert load_profile(path).process("ur10").settings["host"] == "192.168.1.10"


HARDWARE = packaged_profile("hardware")
FILLED = {"<the robot computer's LAN address>": "192.168.1.10",
          "<this machine's certificates folder, e.g. /etc/htmpc/certs>": "/etc/htmpc/certs",
          "<UR10 controller IP address>": "192.168.1.2", "<125.0 for a CB3, 500.0 for an e-Series>": "125.0",
          "<the Puma bus's SocketCAN interface, e.g. can0>": "can0", "<the Motive PC's IP address>": "192.168.1.20",
          "<y or z, as Motive streams>": "y", "<the name of the rigid body on the robot's base>": "ridgeback"}


def test_the_hardware_profile_names_every_address_to_fill_and_checks_once_filled(tmp_path):
    with pytest.raises(ProfileError) as error:
        load_profile(HARDWARE)
    assert f"{len(FILLED)} placeholders" in str(error.value)
    assert all(placeholder in str(error.value) for placeholder in FILLED)
    text = HARDWARE.read_text()
    for placeholder, value in FILLED.items():
        text = text.replace(placeholder, value)
    filled = tmp_path / "hardware.yaml"
    filled.write_text(text)
    profile = load_profile(filled)
    assert [n for g in profile.groups for n in g] == ["router_robot", "router_compute", "router_operator", "recorder",
                                                      "ur10", "ridgeback", "mocap", "htmpc", "planner"]
    assert {n: profile.process(n).settings["backend"] for n in ("ur10", "ridgeback", "mocap")} == {
        "ur10": "rtde", "ridgeback": "can", "mocap": "natnet"}
    # Three machines on an authenticated bus: TLS everywhere, the drivers on the robot holding after a lost stream.
    assert {h: profile.host_of(n) for n, h in (("ur10", "robot"), ("htmpc", "compute"), ("mocap", "compute"))} == {
        "robot": "robot", "compute": "compute"}
    assert profile.security is not None and str(profile.security.certs) == "/etc/htmpc/certs"
    assert all(e.startswith("tls/") for host in profile.hosts.values() for e in host.router)
    assert profile.router_session("router_compute").connect == ("tls/192.168.1.10:7447",)
    assert profile.session("ur10").tls is not None and profile.session("ur10").tls.certificate.name == "driver.pem"
    assert all(profile.process(n).settings["after_command_loss"] == "hold" for n in ("ur10", "ridgeback"))
    from htmpc_stack.preflight import check_profile
    for host in profile.hosts:  # every process's settings are valid (nothing is contacted)
        assert check_profile(str(filled), host) == []


@dataclass(frozen=True, kw_only=True)
class _Link(Settings):
    host: str = setting(Text(), "127.0.0.1", "address")
    port: int = setting(Integer(lo=1, hi=65535), 30004, "port")


@dataclass(frozen=True, kw_only=True)
class _LinkedConfig(NodeConfig):
    rate_hz: float = 50.0
    link: _Link = setting(Group(_Link), factory=_Link, doc="the device link")
    timeout_s: float = setting(Number(lo=0.0, lo_open=True, unit="s"), 1.0, "timeout")

    def _check(self) -> None:
        if self.timeout_s > 10:
            raise SettingError("timeout_s", f"{self.timeout_s}: link.port {self.link.port} needs less")


def test_the_line_of_a_failing_setting_comes_from_the_errors_path_not_its_text(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[n]]\nprocesses:\n  n:\n    module: x\n"
                    "    settings:\n      link:\n        host: h\n        port: 0\n      timeout_s: 1\n")
    with pytest.raises(ProfileError, match=rf"^{path}:10: processes.n.settings.link: link.port 0: expected an "
                                           r"integer in \[1, 65535\]$"):
        node_config(load_profile(path), "n", _LinkedConfig)
    path.write_text(path.read_text().replace("port: 0", "port: 1").replace("timeout_s: 1", "timeout_s: 20"))
    with pytest.raises(ProfileError, match=rf"^{path}:11: processes.n.settings: timeout_s 20.0: link.port 1"):
        node_config(load_profile(path), "n", _LinkedConfig)
