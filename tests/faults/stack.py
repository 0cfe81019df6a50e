"""Helpers of the fault tests: short profiles, the ``htmpc-stack`` CLI as a child process, and the check
that no process of a stack is left."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml
from helpers import free_port

from htmpc_stack.profiles import packaged_profile

REPO = Path(__file__).resolve().parents[2]
SIM_PROFILE = packaged_profile("sim")
FIXTURES = REPO / "tests" / "fixtures"
HERE = Path(__file__).resolve().parent


def child_env() -> dict[str, str]:
    """The environment of the processes a test starts: this tree, the test nodes, no inherited run id."""
    env = {k: v for k, v in os.environ.items() if k != "HTMPC_RUN_ID"}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(FIXTURES), str(HERE)])
    return env


def short_profile(path: Path, processes: dict[str, dict[str, Any]], groups: list[list[str]],
                  router: str | None = None, *, own_router: bool = True) -> Path:
    """A profile derived from the sim profile (robot, router process, lease) with light processes.

    ``own_router`` False leaves the router process out: the stack joins the bus of ``router``.
    """
    raw = yaml.safe_load(SIM_PROFILE.read_text())
    doc = {
        "robot": raw["robot"],
        "router": router or f"tcp/127.0.0.1:{free_port()}",
        "lease_ms": 1000,
        "groups": [["router"], *groups] if own_router else groups,
        "processes": {"router": raw["processes"]["router"], **processes} if own_router else processes,
    }
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


class Cli:
    """``python -m stack_cli ARGS`` in its own process group, output in files."""

    def __init__(self, tmp: Path, tag: str, *args: str) -> None:
        self.out_path, self.err_path = tmp / f"{tag}.out", tmp / f"{tag}.err"
        self._out, self._err = open(self.out_path, "wb"), open(self.err_path, "wb")  # noqa: SIM115
        self.popen = subprocess.Popen([sys.executable, "-m", "stack_cli", *args], cwd=REPO,
                                      env=child_env(), stdout=self._out, stderr=self._err,
                                      stdin=subprocess.DEVNULL, process_group=0)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def out(self) -> str:
        return self.out_path.read_text(errors="replace")

    def err(self) -> str:
        return self.err_path.read_text(errors="replace")

    def wait_output(self, text: str, timeout_s: float, *, stream: str = "out") -> None:
        """Wait until ``text`` is printed; fail (with the output) if the CLI exits or time runs out."""
        deadline = time.monotonic() + timeout_s
        while text not in (self.out() if stream == "out" else self.err()):
            if self.popen.poll() is not None:
                raise AssertionError(f"htmpc-stack exited ({self.popen.returncode}) before printing {text!r}:\n"
                                     f"{self.out()}\n{self.err()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"no {text!r} after {timeout_s} s:\n{self.out()}\n{self.err()}")
            time.sleep(0.1)

    def wait(self, timeout_s: float) -> int:
        try:
            return self.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"htmpc-stack still running after {timeout_s} s:\n{self.out()}\n{self.err()}") \
                from None

    def close(self) -> None:
        """Kill it if it still runs (a failed test) and close the files."""
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait(10)
        self._out.close()
        self._err.close()


def run_pids(log_dir: Path, names: Iterable[str] = (), timeout_s: float = 30.0) -> dict[str, int]:
    """The PIDs in the supervisor's ``run.json`` once it lists every one of ``names``."""
    deadline = time.monotonic() + timeout_s
    path = log_dir / "run.json"
    while True:
        try:
            pids = json.loads(path.read_text())["processes"]
        except (OSError, ValueError):
            pids = {}
        if set(names) <= set(pids):
            return {n: int(p) for n, p in pids.items()}
        if time.monotonic() > deadline:
            raise AssertionError(f"{path} does not list {sorted(names)} after {timeout_s} s: {pids}")
        time.sleep(0.1)


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, process group) of a process, or None if there is none."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    return fields[0], int(fields[2])


def members(groups: Iterable[int]) -> list[int]:
    """The live (not zombie) processes in any of the process groups ``groups``."""
    wanted = set(groups)
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            stat = _stat(int(entry.name))
            if stat is not None and stat[1] in wanted and stat[0] != "Z":
                found.append(int(entry.name))
    return found


def running(pid: int) -> bool:
    """A stack child (a process-group leader) with this PID still runs."""
    stat = _stat(pid)
    return stat is not None and stat[0] != "Z" and stat[1] == pid


def assert_none_left(pids: Iterable[int], timeout_s: float = 20.0) -> None:
    """Every process group of a stack's children (pgid = the child's PID) empties within ``timeout_s``.

    On failure the leftovers are killed (by their groups) before the assertion fails.
    """
    groups = set(pids)
    deadline = time.monotonic() + timeout_s
    while (left := members(groups)) and time.monotonic() < deadline:
        time.sleep(0.1)
    if left:
        for group in groups:
            try:
                os.killpg(group, signal.SIGKILL)
            except ProcessLookupError:
                pass
        raise AssertionError(f"processes of the stack still running after {timeout_s} s: {left}")
