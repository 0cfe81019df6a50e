"""Item 3: an early start-up failure took about 60 s to report: the shutdown waited SIGINT, SIGTERM,
SIGKILL for every group, also those never launched, and logged "still running after SIGINT" for
processes that never existed.

Now the failure is reported within seconds with the cause from the failing process's own output, and
only processes that exist are waited for.
"""

from __future__ import annotations

import logging
import socket
import time

import pytest

from htmpc_stack.profile import load_profile
from htmpc_stack.supervisor import StartupError, Supervisor

from .stack import assert_none_left, short_profile

pytestmark = pytest.mark.slow

FEW_SECONDS = 20.0
"""Generous on a busy 2-core machine; the old shutdown alone took 3 x 5 s per group never launched."""


def started_pids(sup: Supervisor) -> list[int]:
    return [p.pid for p in sup.processes.values() if p.pid is not None]


def test_early_failure_is_reported_fast_with_its_cause(tmp_path, caplog):
    caplog.set_level(logging.WARNING, logger="htmpc_stack.supervisor")
    profile = load_profile(short_profile(tmp_path / "p.yaml", {
        "good": {"module": "supervised_dummy"},
        "broken": {"module": "supervised_dummy", "settings": {"fail_at_start": True}},
        "later": {"module": "supervised_dummy"},
        "last": {"module": "supervised_dummy"},
    }, [["good"], ["broken"], ["later"], ["last"]]))
    sup = Supervisor(profile, tmp_path / "logs", startup_timeout_s=60)  # default 5 s per stop step
    began = time.monotonic()
    with pytest.raises(StartupError) as exc:
        sup.start()
    elapsed = time.monotonic() - began
    assert exc.value.process == "broken"
    assert "configured to fail at start" in str(exc.value)  # its own output, quoted
    assert elapsed < FEW_SECONDS, f"reported after {elapsed:.1f} s"
    assert not sup.processes["later"].started and not sup.processes["last"].started
    assert not [r for r in caplog.records if "still running" in r.getMessage()], caplog.text
    assert_none_left(started_pids(sup))


def test_router_that_cannot_listen_is_reported_with_its_own_words(tmp_path, monkeypatch):
    # The port is taken after the pre-flight check (a race): the router itself fails, and says why.
    monkeypatch.setattr(Supervisor, "check_router_port", lambda self: None)
    with socket.socket() as squatter:
        squatter.bind(("127.0.0.1", 0))
        squatter.listen()
        profile = load_profile(short_profile(tmp_path / "p.yaml", {"a": {"module": "supervised_dummy"}}, [["a"]],
                                             router=f"tcp/127.0.0.1:{squatter.getsockname()[1]}"))
        sup = Supervisor(profile, tmp_path / "logs", startup_timeout_s=60)
        began = time.monotonic()
        with pytest.raises(StartupError) as exc:
            sup.start()
    assert time.monotonic() - began < FEW_SECONDS
    assert exc.value.process == "router"
    message = str(exc.value).lower()
    assert "cannot listen on" in message and "address already in use" in message, exc.value
    assert not sup.processes["a"].started
    assert_none_left(started_pids(sup))
