"""The package as a lab installs it: ``pip wheel`` of the checkout, installed into a fresh virtual environment
outside the checkout; from an empty folder, ``htmpc-stack`` finds its packaged profiles and runs the delivery
demo in lockstep to 6/6 tasks (the profile exported and moved onto a free port).

The checkout is on no path of the installed stack: the folder is empty, the environment is clean (no
``PYTHONPATH``), and ``htmpc_stack`` (with every package of the stack) imports from the new environment.

The third-party dependencies are the test environment's own (the lock file's versions), reached through a
``.pth`` line naming its site-packages: a plain path entry, so the editable install's finder there is not
run and the checkout stays off the path (asserted). The wheel goes in with ``--no-deps`` and ``pip check``
then proves its declared dependencies are met. Downloading them again (about 1 GB, pip keeps no cache on
these machines) would cost minutes of every CI run; ``HTMPC_WHEEL_TEST_DEPS=install`` does it anyway.
Costs: the wheel about 10 s, the environment about 10 s, the demo 30 s idle (minutes on a loaded 2-core
machine); each step's time is in the failure message and printed (``-s``).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
import yaml
from helpers import free_port

pytestmark = [pytest.mark.slow]

REPO = Path(__file__).resolve().parents[1]


def _packages(root: Path) -> list[str]:
    """The top-level packages of a source tree (a folder with an ``__init__.py``), tests aside."""
    return sorted(p.parent.name for p in root.glob("*/__init__.py") if p.parent.name != "tests")


def _sources(target: Path) -> Path:
    """The checkout's files (tracked, and new ones git does not ignore) copied to ``target``: the wheel is
    built from what a clone would hold, and the build writes nothing into the checkout."""
    listed = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=REPO,
                            capture_output=True, check=True).stdout.decode().split("\0")
    for name in filter(None, listed):
        source = REPO / name
        if source.is_file():  # a tracked file deleted in the work tree is not listed as a file
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            (target / name).write_bytes(source.read_bytes())
    return target


def _run(cmd: list[str | Path], times: dict[str, float], step: str, **kwargs) -> subprocess.CompletedProcess:
    started = time.monotonic()
    done = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, check=False, **kwargs)
    times[step] = round(time.monotonic() - started, 1)
    assert done.returncode == 0, f"{step} failed ({times}):\n{done.stdout[-4000:]}\n{done.stderr[-4000:]}"
    return done


def _install(bin_: Path, wheel: Path, venv: Path, env: dict[str, str], times: dict[str, float]) -> list[str]:
    """Install the wheel into the venv; return the borrowed site-packages (none with the full install)."""
    if os.environ.get("HTMPC_WHEEL_TEST_DEPS") == "install":
        _run([bin_ / "python", "-m", "pip", "install", "--quiet", "--no-compile", "-c", REPO / "constraints.txt",
              wheel], times, "pip install", env=env, timeout=1800)
        return []
    borrowed = [p for p in sys.path if p.endswith("site-packages") and Path(p).is_dir()]
    (site,) = venv.glob("lib/python*/site-packages")
    (site / "zz_test_dependencies.pth").write_text("".join(f"{p}\n" for p in borrowed))
    _run([bin_ / "python", "-m", "pip", "install", "--quiet", "--no-compile", "--no-deps", wheel], times,
         "pip install", env=env, timeout=600)
    _run([bin_ / "python", "-m", "pip", "check"], times, "pip check", env=env)
    return borrowed


def test_the_wheel_installed_elsewhere_runs_the_lockstep_demo_from_an_empty_folder(tmp_path: Path) -> None:
    if not (REPO / ".git").exists():
        pytest.skip("not a git checkout: the wheel is built from the checkout's tracked files")
    times: dict[str, float] = {}
    src = _sources(tmp_path / "src")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", tmp_path / "dist", src], times,
         "pip wheel")
    (wheel,) = (tmp_path / "dist").glob("htmpc_stack-*.whl")
    packages = _packages(src)
    shipped = sorted({n.split("/")[0] for n in zipfile.ZipFile(wheel).namelist() if n.count("/") == 1
                      and n.endswith("/__init__.py")})
    assert shipped == packages, f"pyproject's packages list: the wheel has {shipped}, the checkout {packages}"
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", venv], times, "venv")
    bin_ = venv / "bin"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env["PATH"] = f"{bin_}{os.pathsep}{env.get('PATH', '')}"
    deps_dirs = _install(bin_, wheel, venv, env, times)

    empty = tmp_path / "run"
    empty.mkdir()
    where = _run([bin_ / "python", "-c", "import importlib, sys\n"
                  f"for name in {packages!r}: print(importlib.import_module(name).__file__)\n"
                  "print('\\n'.join(p for p in sys.path if p))"], times, "imports", cwd=empty, env=env)
    paths = where.stdout.split()
    assert paths and all(str(REPO) not in p for p in paths if p not in deps_dirs), paths  # no module, no entry
    assert all(Path(p).is_relative_to(venv) for p in paths[:len(packages)]), paths

    refused = subprocess.run([bin_ / "htmpc-stack", "demo", "--profile", "lokstep"], cwd=empty, env=env,
                             capture_output=True, text=True, check=False, timeout=120)
    assert refused.returncode == 2 and "no packaged profile 'lokstep'; the packaged profiles: hardware" in \
        refused.stderr, refused.stderr
    exported = _run([bin_ / "htmpc-stack", "profiles", "export", "mine", "lockstep"], times, "export", cwd=empty,
                    env=env)
    assert exported.stdout.split() == ["mine/lockstep.yaml"]
    profile = empty / "mine" / "lockstep.yaml"
    raw = yaml.safe_load(profile.read_text())
    raw["router"] = f"tcp/127.0.0.1:{free_port()}"  # the shipped port may be another stack's
    profile.write_text(yaml.safe_dump(raw, sort_keys=False))
    demo = _run([bin_ / "htmpc-stack", "demo", "--profile", "mine/lockstep.yaml", "--no-record", "--timeout", "900"],
                times, "demo", cwd=empty, env=env, timeout=1800)
    assert "mission completed: 6/6 tasks" in demo.stdout, f"{times}\n{demo.stdout}\n{demo.stderr}"
    assert sorted(p.name for p in empty.iterdir()) == ["mine", "results"]  # the logs, nothing else
    print(f"wheel test step times [s]: {times}")
