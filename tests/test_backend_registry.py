"""Backends own their settings: the profile's section named after the backend, checked by the backend's own
settings class; the registry the one place backend names are compared (htmpc_stack/registry.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from drivers.ur10.backend import ARM_BACKENDS
from drivers.ur10.config import UR10Config
from drivers.ur10.node import probe
from drivers.ur10.rtde_settings import RTDESettings
from htmpc_stack.profile import ProfileError, load_profile, node_config
from htmpc_stack.registry import NoSettings
from stackbase.errors import ConfigError

PROFILE = """\
robot: mm1
router: tcp/127.0.0.1:7447
groups: [[ur10]]
processes:
  ur10:
    module: drivers.ur10
    settings:
      backend: rtde
{body}"""


def _config(tmp_path: Path, body: str) -> UR10Config:
    path = tmp_path / "profile.yaml"
    path.write_text(PROFILE.format(body=body))
    return node_config(load_profile(path), "ur10", UR10Config)


def test_the_backend_reads_its_own_section_of_the_profile(tmp_path: Path) -> None:
    config = _config(tmp_path, "      watchdog_s: 0.1\n      rtde: {host: 192.168.1.10, rtde_port: 30014}\n")
    rtde = RTDESettings.of(config)
    assert (config.watchdog_s, rtde.host, rtde.rtde_port, rtde.secondary_port) == (0.1, "192.168.1.10", 30014, 30002)
    assert RTDESettings.of(_config(tmp_path, "")).host == "127.0.0.1"  # no section: every default


@pytest.mark.parametrize("flat", ["host: 192.168.1.10", "rtde_port: 30014", "use_dashboard: false"])
def test_an_old_flat_setting_is_refused_with_the_new_form(tmp_path: Path, flat: str) -> None:
    key, value = flat.split(": ")
    with pytest.raises(ProfileError) as error:
        _config(tmp_path, f"      {flat}\n")
    text = str(error.value)
    assert f"profile.yaml:9: processes.ur10.settings: {key}: a setting of the 'rtde' backend" in text, text
    assert f"settings: {{backend: rtde, rtde: {{{key}: " in text and value in text, text


def test_a_bad_backend_setting_names_its_own_line(tmp_path: Path) -> None:
    with pytest.raises(ProfileError) as error:
        _config(tmp_path, "      rtde:\n        host: 10.0.0.1\n        rtde_port: 0\n")
    assert "profile.yaml:11: processes.ur10.settings.rtde: rtde.rtde_port 0: expected" in str(error.value)
    with pytest.raises(ProfileError, match=r"profile.yaml:9: .*rtde.hots: unknown setting of the 'rtde' backend; "
                                           "valid: auto_power_on, "):
        _config(tmp_path, "      rtde: {hots: 10.0.0.1}\n")
    with pytest.raises(ProfileError, match=r"rtde.program_watchdog_s 0.01: expected a number in \[0.016, 10\]"):
        _config(tmp_path, "      rtde: {program_watchdog_s: 0.01}\n")  # two driver periods at 125 Hz


def test_a_section_of_a_backend_not_chosen_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"^rtde: the settings of the 'rtde' backend, but backend is 'sim'"):
        UR10Config.profile_settings({"backend": "sim", "rtde": {"host": "10.0.0.1"}})
    with pytest.raises(ConfigError, match=r"^backend_settings: write the backend's settings under its name"):
        UR10Config.profile_settings({"backend": "rtde", "backend_settings": {}})


def test_each_backend_declares_its_settings_lockstep_and_probe() -> None:
    assert ARM_BACKENDS.settings_class("sim") is NoSettings and ARM_BACKENDS.settings_class("rtde") is RTDESettings
    with pytest.raises(ConfigError, match=r"^sim.host: unknown setting of the 'sim' backend; valid: none"):
        UR10Config(name="ur10", backend="sim", backend_settings={"host": "10.0.0.1"})
    with pytest.raises(ConfigError, match=r"^lockstep: only the 'sim' backend runs on simulated time, not 'rtde'"):
        UR10Config(name="ur10", backend="rtde", lockstep=True)
    assert probe(UR10Config(name="ur10", backend="sim")) == [
        "ur10: backend sim: the simulated arm, no device to probe"]
    with pytest.raises(ConfigError, match=r"^unknown UR10 backend 'ur5'; known: rtde, sim"):
        UR10Config(name="ur10", backend="ur5")
