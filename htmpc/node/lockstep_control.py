"""Lockstep: the controller node drives simulated time, one instant per loop period of it.

With ``lockstep: true`` (and simplant, drivers, mocap and planner in lockstep), for each instant t (every
``1 / rate_hz`` of simulated time) the engine waits until the arm joint state and odometry stamped t, the
pose transmitted at t and the planner's window stamped t have arrived, commands (and solves, every
``rate_hz / control_rate_hz`` instants, in line), then asks the plant to step once the commands stamped t
have reached it. Nothing then depends on wall time, so two runs are identical. Simulated time starts with
the first window. Inputs that do not come within ``lockstep_wait_s`` are replaced by the newest ones,
with a warning (the run is then no longer deterministic).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from functools import partial

from htmpc.node.config import HTMPCNodeConfig
from htmpc.node.logic import ControlInputs, ControlLogic, StatusReport, VelocityCommand
from htmpc_stack.runtime import Input, InstantGate, state_instant
from htmpc_stack.runtime.lockstep import POLL_S
from stackbase.units import NS_PER_S


class LockstepControl:
    """The lockstep engine of the controller node: each :meth:`tick` serves one simulated instant.

    ``messages()`` returns the newest (pose, arm, odometry, window) messages; ``request_step(t)`` asks the
    plant to step from instant ``t`` [ns] once its commands stamped ``t`` are in.
    """

    def __init__(self, logic: ControlLogic, config: HTMPCNodeConfig, *, gate: InstantGate,
                 messages: Callable[[], ControlInputs],
                 publish_command: Callable[[VelocityCommand], None],
                 publish_status: Callable[[StatusReport], None],
                 request_step: Callable[[int], None],
                 stopping: Callable[[], bool], log: logging.Logger) -> None:
        self.logic = logic
        self.config = config
        self.gate = gate
        self._messages = messages
        self._publish_command = publish_command
        self._publish_status = publish_status
        self._request_step = request_step
        self._stopping = stopping
        self._log = log
        self._instant_ns = 0  # the simulated instant being served [ns]; the node's clock
        self._next_instant_ns: int | None = None  # the instant whose inputs the engine waits for
        self._instants = 0  # instants stepped since simulated time started
        self._announced_wait = False

    def now_ns(self) -> int:
        """The stack clock: the simulated instant being served [ns] (0 before simulated time starts)."""
        return self._instant_ns

    def degraded(self) -> bool:
        return self.logic.degraded()

    def on_arm_state(self, message: object) -> None:
        """Zenoh thread: wake the instant waiting for its inputs."""
        self.gate.notify(message)

    on_input = on_arm_state

    def tick(self) -> None:
        """Serve one simulated instant: wait for its inputs, command (and solve when due), step the plant."""
        instant_ns = self._await_instant()
        if instant_ns is None:
            return
        if self._next_instant_ns is None:
            self._log.info("lockstep: simulated time starts at t = %.3f s", instant_ns / NS_PER_S)
        self._instant_ns = instant_ns
        inputs = self._current()
        x = self.logic.observe(inputs, instant_ns)
        if self._instants % self.config.instants_per_control_step == 0:
            output = self.logic.control_step(inputs, instant_ns)
            if output.command is not None:
                self._publish_command(output.command)
            self._publish_status(output.status)
        command = self.logic.command(instant_ns, x)
        if command is not None:
            self._publish_command(command)
        self._request_step(instant_ns)
        self._next_instant_ns = instant_ns + self.config.instant_ns
        self._instants += 1

    def shutdown(self) -> None:
        """Command zero once: time does not advance any more."""
        self._publish_command(self.logic.close())

    # ----------------------------------------------------------------------------------------------
    def _current(self) -> ControlInputs:
        """The inputs of the instant, current by their stamps (no wall-clock ages)."""
        m = self._messages()
        return ControlInputs(Input.current(m.pose.message), Input.current(m.arm.message),
                             Input.current(m.odom.message), m.window, source_conflict=m.source_conflict,
                             resumes=m.resumes)

    def _await_instant(self) -> int | None:
        """The instant [ns] once all its inputs are in, or None (stopping, or waiting for the first window:
        simulated time starts with the mission)."""
        if self._next_instant_ns is None:  # before simulated time starts: the plant's current instant
            if not self._announced_wait:
                self._log.info("lockstep: simulated time starts once the state and a task window are in")
                self._announced_wait = True
            arm = self._messages().arm.message
            if arm is None or not self.gate.wait(partial(self._instant_ready, arm.stamp_ns), POLL_S):
                time.sleep(POLL_S if arm is None else 0.0)
                return None
            return arm.stamp_ns
        instant_ns = self._next_instant_ns
        if self.gate.wait(partial(self._instant_ready, instant_ns), self.config.lockstep_wait_s):
            return instant_ns
        if self._stopping():
            return None
        self._log.warning("lockstep: the inputs of t = %.3f s are not all in after %g s (newest: %s); going on "
                          "with the newest inputs", instant_ns / NS_PER_S, self.config.lockstep_wait_s,
                          self._inputs_seen())
        return instant_ns

    def _instant_ready(self, instant_ns: int) -> bool:
        """The state of ``instant_ns`` [ns] and the planner's window for it are in."""
        m = self._messages()
        return (state_instant(m.arm.message, m.odom.message, m.pose.message) == instant_ns
                and m.window is not None and m.window.stamp_ns == instant_ns)

    def _inputs_seen(self) -> str:
        """Diagnostics: the instants the newest inputs belong to [s]."""
        def seconds(stamp_ns: int | None) -> str:
            return "none" if stamp_ns is None else f"{stamp_ns / NS_PER_S:.3f} s"

        m = self._messages()
        arm, odom, pose, window = m.arm.message, m.odom.message, m.pose.message, m.window
        return (f"arm joints {seconds(None if arm is None else arm.stamp_ns)}, "
                f"odometry {seconds(None if odom is None else odom.stamp_ns)}, "
                f"pose transmitted {seconds(None if pose is None else pose.transmit_stamp_ns)}, "
                f"window {seconds(None if window is None else window.stamp_ns)}")
