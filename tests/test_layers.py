"""The layer contracts (pyproject.toml, ``[tool.importlinter]``) hold, and a forbidden import breaks them.

``make lint`` runs the same contracts; here they run on a copy of the source tree, once as it is and once
with one forbidden import added per contract, so a contract that silently stopped checking is caught.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("stackbase", "mm_description", "htmpc", "planner", "experiments", "drivers", "mocap_bridge", "simplant",
            "recordings",
            "htmpc_stack", "protocols", "emulators", "stack_cli")
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def _copy_tree(dest: Path) -> Path:
    for package in PACKAGES:
        shutil.copytree(ROOT / package, dest / package, ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    shutil.copy(ROOT / "pyproject.toml", dest / "pyproject.toml")
    return dest


def _lint(tree: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(LINT_IMPORTS), "--no-cache", str(tree / "pyproject.toml")], cwd=tree,
                          env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"}, capture_output=True, text=True,
                          timeout=120)


@pytest.fixture(scope="module")
def clean_tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _copy_tree(tmp_path_factory.mktemp("layers"))


def test_contracts_hold_on_the_source_tree(clean_tree: Path) -> None:
    result = _lint(clean_tree)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "BROKEN" not in result.stdout


@pytest.mark.parametrize(
    "module, forbidden_import, contract",
    [
        ("stackbase/units.py", "import numpy", "The stack's base (errors, checks of settings, units) imports nothing"),
        ("stackbase/errors.py", "import mm_description.joints", "The stack's base (errors, checks of settings, units)"),
        ("mm_description/joints.py", "import scipy", "The robot description depends on numpy and the stack's base"),
        ("mm_description/joints.py", "import protocols.can_frame", "The robot description depends on numpy and"),
        ("htmpc/sqp.py", "import htmpc_stack.keys", "The controller library"),
        ("htmpc/tasks.py", "import planner.window", "The controller library"),
        ("drivers/ur10/limits.py", "import htmpc.params", "Drivers, mocap bridge and plant never load"),
        ("simplant/plant.py", "import pinocchio", "Drivers, mocap bridge and plant never load"),
        ("drivers/ridgeback/limits.py", "import drivers.ur10.limits", "The hardware faces are siblings"),
        ("planner/window.py", "import simplant.plant", "The planner uses the controller library"),
        ("htmpc_stack/keys.py", "import htmpc.controller", "The bus plumbing knows messages"),
        ("htmpc_stack/supervisor.py", "import stack_cli.monitor", "The bus plumbing knows messages"),
        ("htmpc_stack/profile.py", "import recordings.reader", "The bus plumbing knows messages"),
        ("stack_cli/check.py", "import drivers.ur10", "The command line drives the stack through the plumbing"),
        ("stack_cli/run.py", "import htmpc.controller", "The command line drives the stack through the plumbing"),
        ("drivers/logic.py", "import htmpc_stack.node", "Node logic (inputs in, outputs out, time passed in)"),
        ("htmpc/node/logic.py", "import zenoh", "Node logic (inputs in, outputs out, time passed in)"),
        ("protocols/rtde/protocol.py", "import htmpc_stack.keys", "Wire protocols are pure codecs"),
        ("emulators/ur/__init__.py", "import drivers.ur10", "Hardware emulators stand in for the hardware"),
        ("emulators/ridgeback/node.py", "import drivers.ridgeback", "Hardware emulators stand in for the hardware"),
    ],
)
def test_a_forbidden_import_breaks_its_contract(tmp_path: Path, module: str, forbidden_import: str,
                                                contract: str) -> None:
    tree = _copy_tree(tmp_path)
    path = tree / module
    path.write_text(path.read_text() + f"\n{forbidden_import}  # added by the test\n")
    result = _lint(tree)
    assert result.returncode != 0, result.stdout
    assert "Broken contracts" in result.stdout, result.stdout
    # The report lists the broken contracts' names (wrapped at 80 columns) after that heading.
    broken_section = " ".join(result.stdout.split("Broken contracts", 1)[1].split())
    assert contract in broken_section, result.stdout


def test_the_controller_library_contract_names_every_module_but_its_process() -> None:
    """The library's contract lists its modules (no ignores); a new module left off the list would escape it."""
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    (library,) = [c for c in contracts if c["name"].startswith("The controller library")]
    modules = {p.stem if p.is_file() else p.name for p in (ROOT / "htmpc").iterdir()
               if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").is_file()}
    assert sorted(library["source_modules"]) == sorted(f"htmpc.{m}" for m in modules - {"node"})
    assert not any("ignore_imports" in c for c in contracts)
