"""The multi-host tests' side of a run: each host's share of the stack in its namespace of a
:class:`~htmpc_stack.netns.Lab`, bus taps on the hosts, the operator's CLI, and what they wrote.

Every process is started as a user would start it on that machine (``htmpc-stack up --host NAME`` and
``htmpc-stack demo --host operator``, through ``ip netns exec``), with its output in a file of the test's folder;
:meth:`LabStack.close` stops them (SIGINT, as Ctrl-C: each supervisor stops its share in reverse order), then kills
what is left, by PID.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pytest

from htmpc_stack import netns
from htmpc_stack.netns import Lab
from htmpc_stack.profile import Profile

REPO = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
PYTHON = sys.executable


def lab_or_skip() -> Lab:
    """A started lab; a skip naming the reason where namespaces cannot be made, a failure instead under CI (CI here
    runs as root with ``ip netns`` and must not skip these tests)."""
    reason = netns.unavailable()
    if reason is not None:
        if os.environ.get("CI"):
            pytest.fail(f"CI is set but the network-namespace tests cannot run: {reason}")
        pytest.skip(f"network namespaces unavailable: {reason}")
    return Lab().start()


class Tap:
    """What a ``tests/bus_tap.py`` process heard, read from its file as it grows."""

    def __init__(self, process: subprocess.Popen[bytes], path: Path) -> None:
        self.process = process
        self.path = path
        self._offset = 0
        self._records: list[dict[str, Any]] = []
        self.ready = False

    def records(self, key: str | None = None, since_ns: int = 0) -> list[dict[str, Any]]:
        """The records (``t_ns``, ``key``, ``msg``) read so far of ``key`` (all if None), received at ``since_ns`` or
        after."""
        self._read()
        return [r for r in self._records if (key is None or r["key"] == key) and r["t_ns"] >= since_ns]

    def _read(self) -> None:
        if not self.path.exists():
            return
        with open(self.path, "rb") as f:
            f.seek(self._offset)
            chunk = f.read()
        complete = chunk[:chunk.rfind(b"\n") + 1]
        self._offset += len(complete)
        for line in complete.decode().splitlines():
            record = json.loads(line)
            if record.get("ready"):
                self.ready = True
            else:
                self._records.append(record)


class LabStack:
    """One run of a multi-host profile in a lab: start each host's share, tap the buses, stop it all."""

    def __init__(self, lab: Lab, profile: Profile, folder: Path) -> None:
        self.lab = lab
        self.profile = profile
        self.folder = folder
        self.env = {**os.environ, "HTMPC_RECORD_DIR": str(folder / "recordings"), "PYTHONUNBUFFERED": "1"}
        self._processes: list[tuple[str, subprocess.Popen[Any]]] = []
        self.outputs: dict[str, Path] = {}
        for host, spec in profile.hosts.items():
            assert spec.lan_endpoints == () or all(lab.address(host) in e for e in spec.lan_endpoints), \
                f"the profile's {host} is not the lab's ({lab.address(host)})"

    def start(self, host: str, name: str, argv: list[str]) -> subprocess.Popen[Any]:
        out = self.folder / f"{name}.out"
        self.outputs[name] = out
        process = self.lab.popen(host, argv, cwd=REPO, env=self.env, stdout=open(out, "wb"),  # noqa: SIM115
                                 stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self._processes.append((name, process))
        return process

    def up(self, host: str, *extra: str) -> subprocess.Popen[Any]:
        """``htmpc-stack up --host HOST`` in ``host``."""
        return self.start(host, f"up-{host}", [PYTHON, "-m", "stack_cli", "up", "--profile",
                                               str(self.profile.path), "--host", host, "--log-dir",
                                               str(self.folder / f"logs-{host}"), *extra])

    def demo(self, host: str, *extra: str) -> subprocess.Popen[Any]:
        """``htmpc-stack demo --host HOST --json`` in ``host`` (its JSON summary: :meth:`summary`)."""
        return self.start(host, f"demo-{host}", [PYTHON, "-m", "stack_cli", "demo", "--profile",
                                                 str(self.profile.path), "--host", host, "--json", "--log-dir",
                                                 str(self.folder / f"logs-{host}"), *extra])

    def tap(self, host: str, name: str, keys: Iterable[str], role: str = "recorder") -> Tap:
        """A bus tap on ``host`` (``tests/bus_tap.py``), ready (its subscribers declared) when returned."""
        path = self.folder / f"tap-{name}.jsonl"
        deadline = time.monotonic() + 120.0
        while True:  # its session opens once the host's router listens: retry until it does
            process = self.start(host, f"tap-{name}", [PYTHON, str(TESTS / "bus_tap.py"), "--profile",
                                                       str(self.profile.path), "--host", host, "--role", role,
                                                       "--out", str(path), *keys])
            tap = Tap(process, path)
            while process.poll() is None and not (tap.records() is not None and tap.ready):
                time.sleep(0.1)
            if tap.ready:
                return tap
            if time.monotonic() > deadline:
                raise AssertionError(f"the tap on {host} did not start:\n{self.output(f'tap-{name}')}")
            time.sleep(1.0)

    def cli(self, host: str, *argv: str, timeout_s: float = 90.0) -> subprocess.CompletedProcess[str]:
        """``htmpc-stack ARGV --profile P --host HOST`` in ``host``, to completion."""
        return self.lab.run(host, [PYTHON, "-m", "stack_cli", *argv, "--profile", str(self.profile.path),
                                   "--host", host], cwd=REPO, env=self.env, capture_output=True, text=True,
                            timeout=timeout_s)

    def pid_of(self, host: str, process: str) -> int:
        """The PID of ``process`` of ``host``'s share (its supervisor's ``run.json``)."""
        run = json.loads((self.folder / f"logs-{host}" / "run.json").read_text())
        return int(run["processes"][process])

    def output(self, name: str) -> str:
        path = self.outputs.get(name)
        return path.read_text(errors="replace") if path is not None and path.exists() else ""

    def summary(self, name: str = "demo-operator") -> dict[str, Any]:
        """The JSON summary a ``demo --json`` printed (its progress went to stderr, in the same file)."""
        text = self.output(name)
        start = text.index("{\n")
        return dict(json.JSONDecoder().raw_decode(text[start:])[0])

    def wait_exit(self, process: subprocess.Popen[Any], timeout_s: float) -> int:
        try:
            return process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGINT)
            return process.wait(timeout=60)

    def close(self) -> None:
        """SIGINT to every process still running (the supervisors stop their shares), then SIGKILL what is left."""
        for _, process in reversed(self._processes):
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 60.0
        for _, process in reversed(self._processes):
            try:
                process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=10)


def speed(record: dict[str, Any]) -> float:
    """The largest speed in a plant state (or command) record: |vx|, |vy| [m/s], |wz| [rad/s] of the base, |qd|
    [rad/s] of the arm."""
    msg = record["msg"]
    values = [msg[k] for k in ("vx", "vy", "wz") if k in msg] + list(msg.get("qd", ()))
    return max((abs(v) for v in values), default=0.0)


def moving(records: list[dict[str, Any]], threshold: float) -> bool:
    return any(speed(r) > threshold for r in records)


def still_since(records: list[dict[str, Any]], threshold: float) -> int | None:
    """The receipt time [ns] from which every record is below ``threshold`` (None if the last one is not)."""
    start = None
    for record in records:
        if speed(record) > threshold:
            start = None
        elif start is None:
            start = record["t_ns"]
    return start


def largest(records: list[dict[str, Any]]) -> float:
    return max((speed(r) for r in records), default=-math.inf)
