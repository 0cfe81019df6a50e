"""Fault tests start real processes: they find the test nodes on PYTHONPATH."""

from __future__ import annotations

import os

import pytest

from .stack import FIXTURES, HERE


@pytest.fixture(autouse=True)
def test_nodes_on_path(monkeypatch):
    """In-process supervisors pass this environment to their children."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE), str(FIXTURES), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.delenv("HTMPC_RUN_ID", raising=False)
