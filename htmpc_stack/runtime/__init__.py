"""The node runtime: clocks, the logic interface and the runners (real time, lockstep) that feed logic.

Choosing the runner (:func:`runner_for`) is the one place where a node becomes real-time or lockstep.
"""

from __future__ import annotations

from htmpc_stack.runtime.clock import Clock, FakeClock, SystemClock
from htmpc_stack.runtime.lockstep import InstantGate, LockstepRunner, state_instant
from htmpc_stack.runtime.logic import Input, NodeLogic, Now
from htmpc_stack.runtime.realtime import RealTimeRunner
from htmpc_stack.runtime.runner import Runner
from htmpc_stack.runtime.schedule import PhaseLock, TickSchedule


def runner_for(*, rate_hz: float, lockstep: bool, waits_for_instants: bool, clock: Clock | None = None) -> Runner:
    """The runner of a node: :class:`RealTimeRunner` at ``rate_hz`` [Hz], or in lockstep a
    :class:`LockstepRunner`, back to back if the node's tick ``waits_for_instants``, else idling at ``rate_hz``."""
    if not lockstep:
        return RealTimeRunner(rate_hz, clock)
    return LockstepRunner(None if waits_for_instants else 1.0 / rate_hz)


__all__ = ["Clock", "FakeClock", "Input", "InstantGate", "LockstepRunner", "NodeLogic", "Now", "PhaseLock",
           "RealTimeRunner", "Runner", "SystemClock", "TickSchedule", "runner_for", "state_instant"]
