"""The delivery demo with the base on the real protocol: ``htmpc-stack demo`` on profiles/hil-base.yaml (on free
ports): the Ridgeback driver (backend ``can``) talks Puma CAN over SLCAN to the Ridgeback emulator node, whose
four drivers turn simplant's base; the arm and the mocap stay on their sim backends.

About 35 s on a 2-core machine (the stack's start, then the six tasks in about 25 s of stack time); the
mission limit is generous, nothing asserts a duration.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from helpers import collecting, free_port, wait_until

from htmpc_stack.keys import Keys
from htmpc_stack.messages import PlanProgress
from htmpc_stack.profile import derive_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.zconfig import loopback_endpoint, open_session, peer_config

pytestmark = [pytest.mark.realtime, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[1]
HIL_BASE = packaged_profile("hil-base")


def test_the_delivery_demo_completes_with_the_base_on_puma_can(tmp_path: Path) -> None:
    port = free_port()
    profile = derive_profile(HIL_BASE, tmp_path / "hil-base.yaml", router=loopback_endpoint(free_port()),
                             settings={"ridgeback_emulator": {"slcan_port": port},
                                       "ridgeback": {"can": {"channel": f"socket://127.0.0.1:{port}"}}})
    assert profile.process("ridgeback").settings["backend"] == "can"
    logs = tmp_path / "logs"
    done = subprocess.run([sys.executable, "-m", "stack_cli", "demo", "--profile", str(profile.path),
                           "--log-dir", str(logs), "--timeout", "90"], cwd=REPO, capture_output=True, text=True,
                          timeout=300, check=False)
    assert done.returncode == 0, f"{done.stdout}\n{done.stderr}\nlogs in {logs}"
    assert "mission completed: 6/6 tasks" in done.stdout, done.stdout
    driver = (logs / "ridgeback.log").read_text()
    assert "the four Puma drivers are configured" in driver and "commanding the Ridgeback" in driver
    assert "Ridgeback stopped" not in driver, driver  # no fault on the bus during the mission
    assert f"SLCAN {port}" in (logs / "ridgeback_emulator.log").read_text()


def test_a_wheel_drivers_power_reset_during_the_delivery_is_reconfigured_and_the_delivery_completes(
        tmp_path: Path) -> None:
    """``htmpc-stack inject ... ridgeback_emulator power-reset RL`` while the base drives: the driver configures every
    Puma driver again and carries on (on_power_reset: reconfigure, as Clearpath's ridgeback_hardware.cpp:136-154)."""
    port = free_port()
    profile = derive_profile(HIL_BASE, tmp_path / "hil-base.yaml", router=loopback_endpoint(free_port()),
                             settings={"ridgeback_emulator": {"slcan_port": port},
                                       "ridgeback": {"can": {"channel": f"socket://127.0.0.1:{port}"}}})
    logs = tmp_path / "logs"
    session = open_session(peer_config(connect=(profile.router,), listen=(), lease_ms=profile.lease_ms))
    demo = subprocess.Popen([sys.executable, "-m", "stack_cli", "demo", "--profile", str(profile.path),
                             "--log-dir", str(logs), "--timeout", "120"], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        with collecting(session, Keys(profile.robot).plan_progress, PlanProgress) as progress:
            wait_until(lambda: progress and progress[-1].elapsed_s > 3.0, "the mission under way", timeout_s=300.0)
            inject = subprocess.run([sys.executable, "-m", "stack_cli", "inject", "--profile", str(profile.path),
                                     "ridgeback_emulator", "power-reset", "RL"], cwd=REPO, capture_output=True,
                                    text=True, timeout=60, check=False)
            assert inject.returncode == 0, inject.stdout + inject.stderr
        out, _ = demo.communicate(timeout=400)
    finally:
        if demo.poll() is None:
            demo.kill()
            demo.wait()
        session.close()
    assert demo.returncode == 0 and "mission completed: 6/6 tasks" in out, f"{out}\nlogs in {logs}"
    driver = (logs / "ridgeback.log").read_text()
    assert "RL (device 2) power flag set" in driver and "configuring every driver again" in driver, driver
    assert driver.count("commanding the Ridgeback") >= 2 and "Ridgeback stopped" not in driver, driver
