"""Both task architectures through the whole stack in lockstep (issue 22): the delivery completes with HT-Arch
and with ST-Arch, and ``htmpc-stack demo --arch both`` reports their mission-time ratio.

One test, two stack runs (the command runs each architecture in a fresh stack, one after the other): the
lockstep profile on a free router port, no recorder. ST-Arch used to stall at its second base pose: the
controller was sent an (x, y) task, so the base never turned to the heading its completion checks.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import free_port

from htmpc_stack.messages import HOLD_BASE_SUFFIX
from htmpc_stack.profile import derive_profile
from htmpc_stack.profiles import packaged_profile
from stack_cli.main import main

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parent.parent
INSTRUCTION = "deliver to Red, Blue, then Yellow"


def test_the_delivery_completes_with_both_architectures_and_the_ratio_is_printed(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    profile = derive_profile(packaged_profile("lockstep"), tmp_path / "lockstep.yaml",
                             router=f"tcp/127.0.0.1:{free_port()}")
    code = main(["demo", "--profile", str(profile.path), "--arch", "both", "--say", INSTRUCTION, "--json",
                 "--no-record", "--log-dir", str(tmp_path / "logs"), "--timeout", "300"])
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    ht, st = report["architectures"]["ht"], report["architectures"]["st"]
    for name, summary in (("HT-Arch", ht), ("ST-Arch", st)):
        not_done = {task: t["blocked_by"] for task, t in summary["tasks"].items() if not t["done"]}
        assert summary["finished"], f"{name} did not complete: {not_done}\n{captured.err[-3000:]}"
        assert (summary["tasks_done"], summary["tasks_total"]) == (6, 6)
    assert code == 0
    assert {t["kind"] for t in ht["tasks"].values()} == {"base", "ee"}
    assert {t["kind"] for t in st["tasks"].values()} == {"base_pose", "ee"}  # the heading reaches the controller
    assert not any(task.endswith(HOLD_BASE_SUFFIX) for task in st["tasks"])  # a base hold is no plan task
    comparison = report["comparison"]
    assert comparison["ht_finished"] and comparison["st_finished"]
    assert comparison["st_over_ht"] == pytest.approx(st["mission_time_s"] / ht["mission_time_s"])
    assert comparison["st_over_ht"] > 1.0  # HT-Arch moves the base on while the EE serves: it is faster
    assert comparison["paper"] == 2.3
