"""The project's error hierarchy and class names, checked over the source of every package."""

from __future__ import annotations

import ast
import importlib
from collections import defaultdict
from pathlib import Path

import pytest

from drivers.errors import UnreachableError
from simplant.errors import PlantConfigError, PlantError
from stackbase.errors import ConfigError, DeviceError, InputError, StackError

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("stackbase", "mm_description", "htmpc", "htmpc_stack", "simplant", "planner", "drivers", "mocap_bridge",
            "recordings", "experiments", "protocols", "emulators", "stack_cli")

KNOWN_DUPLICATES: dict[str, set[str]] = {}
"""Class names defined twice with different meanings (none: a new duplicate fails the test)."""

EXPECTED_BASES: dict[str, tuple[type[BaseException], ...]] = {
    "htmpc_stack.messages.schema.MessageError": (InputError,),
    "htmpc_stack.profile.ProfileError": (ConfigError,),
    "htmpc_stack.supervisor.StartupError": (StackError, RuntimeError),
    "planner.mission_file.MissionFileError": (ConfigError,),
    "planner.language.errors.SceneError": (ConfigError,),
    "planner.language.errors.InstructionError": (InputError,),
    "planner.language.errors.LanguageModelError": (StackError,),
    "drivers.errors.DriverError": (StackError, ValueError),
    "drivers.errors.UnreachableError": (StackError, ValueError, DeviceError),
    "stackbase.errors.DeviceError": (StackError,),
    "mocap_bridge.errors.MocapError": (StackError, ValueError),
    "simplant.errors.PlantError": (StackError, ValueError),
    "simplant.errors.PlantConfigError": (PlantError, ConfigError),
    "protocols.rtde.errors.RTDEProtocolError": (InputError,),
    "protocols.puma.errors.PumaProtocolError": (InputError,),
    "protocols.slcan.errors.SlcanError": (InputError,),
    "protocols.can_frame.CanFrameError": (InputError,),
    "protocols.socketcand.errors.SocketcandError": (InputError,),
    "emulators.ridgeback.errors.RidgebackEmulatorError": (StackError, ValueError),
    "protocols.vrpn.errors.VrpnProtocolError": (InputError,),
    "protocols.natnet.errors.NatNetProtocolError": (InputError,),
    "emulators.mocap.plant_source.TrajectoryFileError": (ConfigError,),
    "recordings.errors.RecordingError": (InputError,),
}
"""Where the stack's own errors sit, keeping the ValueError or RuntimeError their callers catch."""


def _classes() -> dict[str, list[tuple[str, ast.ClassDef]]]:
    found: dict[str, list[tuple[str, ast.ClassDef]]] = defaultdict(list)
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            module = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
            for node in ast.parse(path.read_text(encoding="utf-8")).body:
                if isinstance(node, ast.ClassDef):
                    found[node.name].append((module, node))
    return found


def test_no_two_classes_share_a_name_except_the_known_ones() -> None:
    duplicates = {name: {module for module, _ in where} for name, where in _classes().items() if len(where) > 1}
    assert duplicates == KNOWN_DUPLICATES


def test_every_error_class_is_a_stack_error() -> None:
    errors = [(module, name) for name, where in _classes().items() for module, _ in where
              if name.endswith("Error")]
    assert {f"{module}.{name}" for module, name in errors} >= set(EXPECTED_BASES)
    for module, name in errors:
        cls = getattr(importlib.import_module(module), name)
        if isinstance(cls, type) and issubclass(cls, BaseException):  # not a record such as NormalisedError
            assert issubclass(cls, StackError), f"{module}.{name} does not derive from StackError"


@pytest.mark.parametrize("qualified", sorted(EXPECTED_BASES))
def test_error_bases(qualified: str) -> None:
    module, name = qualified.rsplit(".", 1)
    cls = getattr(importlib.import_module(module), name)
    assert all(issubclass(cls, base) for base in EXPECTED_BASES[qualified])


def test_a_device_error_is_not_a_configuration_error() -> None:
    assert not issubclass(DeviceError, ValueError)  # launch: exit status 3 (device unreachable), not 2


def test_the_zconfig_policy_error_is_the_shared_config_error() -> None:
    from htmpc_stack import zconfig

    assert zconfig.ConfigError is ConfigError


def test_the_exit_status_follows_the_kind_never_the_value_error_base() -> None:
    from stackbase.errors import exit_of

    assert exit_of(PlantError("the scene does not compile")) == (4, "start-up failed")  # a ValueError too
    assert exit_of(PlantConfigError("PlantConfig.dt bad")) == (2, "configuration error")
    assert exit_of(UnreachableError("no answer")) == (3, "device unreachable")
    assert exit_of(ValueError("outside the hierarchy")) == (2, "configuration error")
