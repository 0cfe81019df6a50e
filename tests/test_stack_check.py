"""``htmpc-stack check``: which processes are devices, the UR10's probe against the emulator, the whole command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from helpers import free_port

from drivers.ridgeback.node import main as ridgeback_main
from drivers.ur10.node import main as ur10_main
from emulators.ridgeback.config import RidgebackEmulatorConfig
from emulators.ridgeback.emulator import RidgebackEmulator
from emulators.ur.config import EmulatorConfig
from emulators.ur.emulator import UREmulator
from emulators.ur.joint_source import FirstOrderJointModel
from htmpc_stack.check import format_results, split_profile
from htmpc_stack.launch import EXIT_DEVICE
from htmpc_stack.profile import derive_profile, load_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.zconfig import loopback_endpoint

REPO = Path(__file__).resolve().parents[1]
HIL_ARM = packaged_profile("hil-arm")
Q0 = (1.0, -1.5, 1.2, -0.5, 0.3, 0.1)
PROFILE = """\
robot: mm1
router: tcp/127.0.0.1:{router}
groups: [[ur10]]
processes:
  ur10:
    module: drivers.ur10
    hardware: true
    settings: {{backend: rtde, rtde: {{rtde_port: {rtde}, secondary_port: {secondary}, dashboard_port: {dashboard},
                                     connect_timeout_s: 1.0}}}}
"""


def test_the_check_starts_what_stands_before_the_devices_and_probes_the_hardware_processes() -> None:
    before, devices = split_profile(load_profile(HIL_ARM))
    assert before.groups == (("router",), ("simplant",), ("ur_emulator",))
    assert devices == ("ur10",)
    sim_before, sim_devices = split_profile(load_profile(packaged_profile("sim")))
    assert sim_devices == () and sim_before.groups == load_profile(packaged_profile("sim")).groups
    assert format_results([]) == ["no device processes in this profile (none is hardware: true): nothing to check"]


def _profile(tmp_path: Path, emu: UREmulator | None) -> Path:
    ports = (emu.rtde_port, emu.secondary_port, emu.dashboard_port) if emu else (free_port(), free_port(), free_port())
    path = tmp_path / "profile.yaml"
    path.write_text(PROFILE.format(router=free_port(), rtde=ports[0], secondary=ports[1], dashboard=ports[2]))
    return path


def test_the_ur10_probe_reports_the_controller_and_moves_nothing(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    emu = UREmulator(EmulatorConfig(rtde_port=0, dashboard_port=0, secondary_port=0, q0=Q0),
                     FirstOrderJointModel(Q0, tau_s=0.0)).start()
    try:
        emu.controller.power_on()
        emu.controller.brake_release()
        assert ur10_main(["--profile", str(_profile(tmp_path, emu)), "--probe"]) == 0
        out = capsys.readouterr().out
        assert "robot mode RUNNING, safety NORMAL" in out and "URSoftware 3.15" in out
        assert "RTDE 127.0.0.1" in out and "protocol 2" in out and "ready for the driver's program" in out
        assert emu.controller.runtime_state.name == "STOPPED"  # no program was sent, nothing moved
        assert emu.scripts_refused == [] and not any(emu.controller.values(["actual_qd"])["actual_qd"])  # type: ignore[union-attr]
    finally:
        emu.close()


def test_the_ur10_probe_of_a_missing_controller_names_it_and_exits_3(tmp_path: Path,
                                                                      capsys: pytest.CaptureFixture[str]) -> None:
    assert ur10_main(["--profile", str(_profile(tmp_path, None)), "--probe"]) == EXIT_DEVICE
    err = capsys.readouterr().err
    assert "UR Dashboard at 127.0.0.1" in err and "cannot connect" in err


def test_a_node_without_a_device_says_so() -> None:
    done = subprocess.run([sys.executable, "-m", "drivers.ur10", "--profile", str(packaged_profile("sim")),
                           "--probe"], cwd=REPO, capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 0 and "no device to probe" in done.stdout


RIDGEBACK_PROFILE = """\
robot: mm1
router: tcp/127.0.0.1:{router}
groups: [[ridgeback]]
processes:
  ridgeback:
    module: drivers.ridgeback
    hardware: true
    settings: {{backend: can, can: {{interface: slcan, channel: "socket://127.0.0.1:{port}",
                                   options: {{sleep_after_open: 0}}}}}}
"""


def _ridgeback_profile(tmp_path: Path, port: int) -> Path:
    path = tmp_path / "ridgeback.yaml"
    path.write_text(RIDGEBACK_PROFILE.format(router=free_port(), port=port))
    return path


def test_the_ridgeback_probe_finds_the_four_puma_drivers_and_configures_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with RidgebackEmulator(RidgebackEmulatorConfig(slcan_port=0)) as emu:
        assert ridgeback_main(["--profile", str(_ridgeback_profile(tmp_path, emu.slcan_port)), "--probe"]) == 0
        out = capsys.readouterr().out
        assert "the four Puma drivers answer" in out
        for wheel, device in (("FL", 5), ("FR", 4), ("RL", 2), ("RR", 3)):
            assert f"{wheel} device {device}: answering, fault 0x00, power flag 1" in out, out
        assert "bus 48.0 V" in out
        for device in emu.devices.values():  # asked only: not configured, no set-point, nothing moves
            assert device.power_flag == 1 and device.counters.setpoints == 0 and device.encoder_lines == 0


def test_the_ridgeback_probe_names_a_silent_wheel_driver_and_exits_3(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture[str]) -> None:
    with RidgebackEmulator(RidgebackEmulatorConfig(slcan_port=0)) as emu:
        emu.silence("RL")
        assert ridgeback_main(["--profile", str(_ridgeback_profile(tmp_path, emu.slcan_port)), "--probe"]) \
            == EXIT_DEVICE
    err = capsys.readouterr().err
    assert "no answer within" in err and "RL (device 2)" in err, err
    assert "FL device 5: answering" in err  # the others are named as answering


def test_the_ridgeback_probe_of_a_closed_port_exits_3(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert ridgeback_main(["--profile", str(_ridgeback_profile(tmp_path, free_port())), "--probe"]) == EXIT_DEVICE
    assert "cannot be opened" in capsys.readouterr().err


def test_the_simulated_base_has_no_device_to_probe() -> None:
    done = subprocess.run([sys.executable, "-m", "drivers.ridgeback", "--profile", str(packaged_profile("sim")),
                           "--probe"], cwd=REPO, capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 0 and "no device to probe" in done.stdout


@pytest.mark.slow
def test_check_on_the_hil_arm_profile_starts_the_emulator_and_finds_the_controller(tmp_path: Path) -> None:
    rtde, secondary, dashboard = free_port(), free_port(), free_port()
    ports = {"rtde_port": rtde, "secondary_port": secondary, "dashboard_port": dashboard}
    profile = derive_profile(HIL_ARM, tmp_path / "hil-arm.yaml", router=loopback_endpoint(free_port()),
                             settings={"ur_emulator": ports, "ur10": {"rtde": ports}})
    done = subprocess.run([sys.executable, "-m", "stack_cli", "check", "--profile", str(profile.path),
                           "--log-dir", str(tmp_path / "logs")], cwd=REPO, capture_output=True, text=True,
                          timeout=240, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "ur10: ok" in done.stdout and "1/1 devices answered" in done.stdout
    assert f"RTDE 127.0.0.1:{rtde}: protocol 2" in done.stdout
    # Nothing after the devices' group ran: no controller, no planner, no driver loop.
    assert not (tmp_path / "logs" / "htmpc.log").exists() and not (tmp_path / "logs" / "ur10.log").exists()


MOCAP_PROFILE = """\
robot: mm1
router: tcp/127.0.0.1:{router}
groups: [[mocap]]
processes:
  mocap:
    module: mocap_bridge
    hardware: true
    settings: {{backend: natnet, natnet: {{command_port: {port}, base_body: base}}}}
"""


def test_the_mocap_probe_lists_the_bodies_tracked_and_fails_without_the_base(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from emulators.mocap.natnet_server import NatNetServer
    from emulators.mocap.source import RigidBodySample, StaticBodySource
    from mocap_bridge.node import main as mocap_main

    scene = StaticBodySource([RigidBodySample("base", 1, (1.5, -0.5, 0.0), (0.0, 0.0, 0.0, 1.0)),
                              RigidBodySample("red", 2, (3.0, 1.0, 1.2), (0.0, 0.0, 0.0, 1.0))])
    with NatNetServer(scene, command_port=0, data_port=0, rate_hz=50.0) as server:
        path = tmp_path / "mocap.yaml"
        path.write_text(MOCAP_PROFILE.format(router=free_port(), port=server.command_port))
        assert mocap_main(["--profile", str(path), "--probe"]) == 0
        out = capsys.readouterr().out
        assert "natnet: base 'base' at x 1.500 m, y -0.500 m" in out and "bodies tracked: red" in out
        server.set_tracking_lost("base")
        assert mocap_main(["--profile", str(path), "--probe"]) == EXIT_DEVICE
        assert "no frame tracking the base body 'base'" in capsys.readouterr().err


@pytest.mark.slow
def test_check_on_the_hil_base_profile_starts_the_emulator_and_finds_the_four_wheel_drivers(tmp_path: Path) -> None:
    port = free_port()
    profile = derive_profile(packaged_profile("hil-base"), tmp_path / "hil-base.yaml",
                             router=loopback_endpoint(free_port()),
                             settings={"ridgeback_emulator": {"slcan_port": port},
                                       "ridgeback": {"can": {"channel": f"socket://127.0.0.1:{port}"}}})
    done = subprocess.run([sys.executable, "-m", "stack_cli", "check", "--profile", str(profile.path),
                           "--log-dir", str(tmp_path / "logs")], cwd=REPO, capture_output=True, text=True,
                          timeout=240, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "ridgeback: ok" in done.stdout and "1/1 devices answered" in done.stdout
    assert f"CAN bus slcan_tcp socket://127.0.0.1:{port}: the four Puma drivers answer" in done.stdout
    assert "RR device 3: answering, fault 0x00" in done.stdout
    assert not (tmp_path / "logs" / "htmpc.log").exists() and not (tmp_path / "logs" / "ridgeback.log").exists()
