"""Compatibility path: the lockstep rule lives in :mod:`htmpc_stack.runtime.lockstep`."""

from __future__ import annotations

from htmpc_stack.runtime.lockstep import state_instant

__all__ = ["state_instant"]
