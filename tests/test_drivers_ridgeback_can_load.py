"""A silent wheel driver is named within ``wheel_timeout_s`` on a loaded machine (issue 20).

The ``can`` backend runs in this process with the Ridgeback settings of profiles/hil.yaml (its interface, options,
``wheel_timeout_s``), against the standalone emulator as a process; CPU-bound processes run beside both, three times as
many as the machine has cores. The backend is commanded at 50 Hz as the driver's tick does; then ``silence FL``
goes to the emulator's stdin. The fault must name FL within ``wheel_timeout_s`` plus a tolerant margin, and the age
it states must be the wheel's true silence, not the time since the backend last processed one of its (late) replies.
"""

from __future__ import annotations

import logging
import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from helpers import wait_until

from drivers.ridgeback.can_backend import CanBaseBackend
from drivers.ridgeback.config import RidgebackConfig
from htmpc_stack.profile import load_profile
from htmpc_stack.profiles import packaged_profile

pytestmark = [pytest.mark.realtime, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[1]
LOG = logging.getLogger("test_drivers_ridgeback_can_load")
MARGIN_S = 0.5
"""Tolerance beyond wheel_timeout_s for the detection (a loaded 2-core machine stalls for tens of ms)."""
LOADED_S = 5.0
"""How long the base runs under load before the silence."""


def hil_settings() -> dict[str, Any]:
    """The Ridgeback driver's settings in profiles/hil.yaml, less its channel (the emulator's port is free)."""
    settings = dict(load_profile(packaged_profile("hil")).process("ridgeback").settings)
    settings.pop("can_channel")
    return settings


@contextmanager
def emulator_process(*args: str) -> Iterator[tuple[subprocess.Popen[str], str]]:
    process = subprocess.Popen([sys.executable, "-m", "emulators.ridgeback", "--slcan-port", "0", *args], cwd=REPO,
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        channel = None
        assert process.stdout is not None
        for line in process.stdout:
            if line.startswith("slcan "):
                channel = line.split()[1]
            if line.strip() == "ready":
                break
        assert channel is not None, "the emulator did not print its SLCAN channel"
        threading.Thread(target=lambda: [None for _ in process.stdout], daemon=True).start()  # type: ignore[union-attr]
        yield process, channel
    finally:
        if process.poll() is None:
            process.terminate()
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@contextmanager
def cpu_load(count: int) -> Iterator[None]:
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]
    try:
        yield
    finally:
        for hog in hogs:
            hog.kill()
        for hog in hogs:
            hog.wait()


def test_a_silent_wheel_is_named_within_wheel_timeout_s_beside_cpu_bound_processes() -> None:
    settings = hil_settings()
    timeout_s = float(settings["wheel_timeout_s"])
    with emulator_process() as (emulator, channel), cpu_load(3 * (os.cpu_count() or 2)):
        config = RidgebackConfig(name="ridgeback", can_channel=channel, **settings)
        backend = CanBaseBackend(SimpleNamespace(log=LOG), config)  # type: ignore[arg-type]
        stop = threading.Event()

        def command() -> None:  # the driver's 50 Hz tick
            while not stop.wait(0.02):
                backend.send(np.array([0.3, 0.0, 0.0]))

        commander = threading.Thread(target=command, daemon=True)
        commander.start()
        try:
            wait_until(lambda: backend.executing, "commanding", timeout_s=60.0)
            time.sleep(LOADED_S)  # the base runs under load (nothing to observe: the load builds up)
            assert backend.fault() is None, backend.fault()
            assert emulator.stdin is not None
            silenced = time.monotonic()
            emulator.stdin.write("silence FL\n")
            emulator.stdin.flush()
            wait_until(lambda: backend.fault() is not None, "the fault", timeout_s=60.0)
            detected_s = time.monotonic() - silenced
            fault = backend.fault()
        finally:
            stop.set()
            commander.join(timeout=5.0)
            backend.close()
    assert fault is not None and fault.startswith("FL (device 5) silent for"), fault
    said = re.search(r"silent for ([0-9.]+) s", fault)
    assert said is not None, fault
    LOG.warning("FL silenced: named after %.2f s; the fault says %s s", detected_s, said.group(1))
    assert detected_s <= timeout_s + MARGIN_S, (detected_s, timeout_s, fault)
    # the age it states is the wheel's silence (at most the time since the command, at least the timeout)
    assert timeout_s <= float(said.group(1)) <= detected_s + 0.05, (detected_s, fault)
