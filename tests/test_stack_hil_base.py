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
from helpers import free_port

from htmpc_stack.profile import derive_profile
from htmpc_stack.zconfig import loopback_endpoint

pytestmark = [pytest.mark.realtime, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[1]
HIL_BASE = REPO / "profiles" / "hil-base.yaml"


def test_the_delivery_demo_completes_with_the_base_on_puma_can(tmp_path: Path) -> None:
    port = free_port()
    profile = derive_profile(HIL_BASE, tmp_path / "hil-base.yaml", router=loopback_endpoint(free_port()),
                             settings={"ridgeback_emulator": {"slcan_port": port},
                                       "ridgeback": {"can_channel": f"socket://127.0.0.1:{port}"}})
    assert profile.process("ridgeback").settings["backend"] == "can"
    logs = tmp_path / "logs"
    done = subprocess.run([sys.executable, "-m", "htmpc_stack.cli", "demo", "--profile", str(profile.path),
                           "--log-dir", str(logs), "--timeout", "90"], cwd=REPO, capture_output=True, text=True,
                          timeout=300, check=False)
    assert done.returncode == 0, f"{done.stdout}\n{done.stderr}\nlogs in {logs}"
    assert "mission completed: 6/6 tasks" in done.stdout, done.stdout
    driver = (logs / "ridgeback.log").read_text()
    assert "the four Puma drivers are configured" in driver and "commanding the Ridgeback" in driver
    assert "Ridgeback stopped" not in driver, driver  # no fault on the bus during the mission
    assert f"SLCAN {port}" in (logs / "ridgeback_emulator.log").read_text()
