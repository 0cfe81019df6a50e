"""Real time: the controller's 100 Hz command loop and its phase-locked control thread.

The loop (the node's :class:`~htmpc_stack.runtime.RealTimeRunner`, ``rate_hz``) interpolates the commands
from the newest plan. A control thread runs one HTMPC step every ``1 / control_rate_hz`` on a fixed grid, so
the loop never waits on a solve. At each control tick the thread waits for the first arm joint state that
arrives after the tick is due (a cheap subscription hook wakes it; nothing is solved on Zenoh's threads),
solves on the newest state and publishes the new plan's first command the moment the solve returns. A
:class:`~htmpc_stack.runtime.PhaseLock` moves the grid so that this sample arrives just after the tick; a
sample later than ``state_wait_s`` is not waited for. A control step that overruns skips the ticks it
overran: each is a deadline miss, counted in the status. ``realtime_priority`` runs the control thread
under SCHED_FIFO where the system allows it. One lock serialises every call into the logic and orders
the two threads' commands; the solve itself runs outside it.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from functools import partial

from htmpc.node.config import HTMPCNodeConfig
from htmpc.node.logic import ControlInputs, ControlLogic, StatusReport, VelocityCommand
from htmpc_stack.runtime import Clock, Now, PhaseLock, SystemClock, TickSchedule

PHASE_TARGET_S = 0.001
"""Phase lock: the arm sample a control tick waits for should arrive this long after the tick [s]."""
PHASE_TOLERANCE_S = 0.0015
"""Phase lock: waits within this of the target need no correction [s]."""
SHUTDOWN_FLUSH_S = 0.05
"""Time given to the transport to send the final zero commands before the session closes [s]."""


class RealTimeControl:
    """The real-time engine of the controller node: :meth:`tick` is the command loop's tick, the control
    thread starts with the first tick. ``inputs()`` snapshots the inboxes; ``publish_command`` and
    ``publish_status`` send (thread-safe)."""

    def __init__(self, logic: ControlLogic, config: HTMPCNodeConfig, *, inputs: Callable[[], ControlInputs],
                 publish_command: Callable[[VelocityCommand], None],
                 publish_status: Callable[[StatusReport], None],
                 log: logging.Logger, clock: Clock | None = None) -> None:
        self.logic = logic
        self.config = config
        self.clock: Clock = clock or SystemClock()
        self.lock = threading.Lock()  # every call into the logic
        self._inputs = inputs
        self._publish_command = publish_command
        self._publish_status = publish_status
        self._log = log
        self._arrivals = threading.Condition()  # arm arrivals and shutdown wake the control thread
        self._arm_arrival_s = -math.inf  # monotonic arrival of the newest arm joint state, under the condition
        self._arm_arrival_ns = 0  # the same arrival on the stack clock (for the status), under the condition
        self._closing = False  # under the condition: the control thread then neither waits nor publishes
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def now_ns(self) -> int:
        """The stack clock: wall time [ns]."""
        return self.clock.wall_ns()

    def degraded(self) -> bool:
        with self.lock:
            return self.logic.degraded()

    # The command loop. ------------------------------------------------------------------------------
    def tick(self) -> None:
        """One command tick; re-raises a failure of the control thread (the node then stops at zero)."""
        if self._error is not None:
            raise RuntimeError("the control thread failed; stopping") from self._error
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name=f"{self.config.name}-control", daemon=True)
            self._thread.start()
        now = Now.of(self.clock)
        with self.lock:
            command = self.logic.tick(self._inputs(), now)
            if command is not None:
                self._publish_command(command)

    def on_arm_state(self, _message: object) -> None:
        """Zenoh thread: note the arrival and wake a waiting control step; nothing else."""
        with self._arrivals:
            self._arm_arrival_s = self.clock.monotonic_s()
            self._arm_arrival_ns = self.clock.wall_ns()
            self._arrivals.notify_all()

    def on_input(self, _message: object) -> None:
        """Zenoh thread: the other inputs wake nothing in real time."""

    def shutdown(self) -> None:
        """Command zero, stop the control thread, command zero again (no solve can follow it), flush."""
        with self.lock:
            self._publish_command(self.logic.close())
        with self._arrivals:
            self._closing = True
            self._arrivals.notify_all()
        if self._thread is not None:
            self._thread.join()
        with self.lock:
            self._publish_command(self.logic.close())
        time.sleep(SHUTDOWN_FLUSH_S)  # let the transport send it before the session closes

    # The control thread. ---------------------------------------------------------------------------
    def _run(self) -> None:
        """The control thread: one control step per tick of a phase-locked grid; the only user of the controller.

        An exception here is a bug: it is kept for the loop, which re-raises it and so stops the node
        (commanding zero on the way out) instead of running on without a controller.
        """
        try:
            self._ticks()
        except BaseException as error:
            self._error = error
            raise

    def _ticks(self) -> None:
        self._set_realtime_priority()
        clock = self.clock
        period_s = 1.0 / self.config.control_rate_hz
        schedule = TickSchedule(period_s, clock.monotonic_s())
        phase = PhaseLock(PHASE_TARGET_S, PHASE_TOLERANCE_S)
        while True:
            with self._arrivals:
                self._arrivals.wait_for(lambda: self._closing,
                                        timeout=max(0.0, schedule.due_s - clock.monotonic_s()))
                due_s = schedule.due_s
                # The first arm sample after the tick is due; one that is late (a stalled stream) is not
                # waited for beyond state_wait_s: the step then runs on the newest state there is.
                max_wait_s = min(self.config.state_wait_s, 0.5 * period_s)
                arrived = self._arrivals.wait_for(partial(self._arm_arrived_since, due_s), timeout=max_wait_s)
                if self._closing:
                    return
                wait_s = self._arm_arrival_s - due_s if arrived else max_wait_s  # at least that
                trigger_ns = self._arm_arrival_ns if arrived else 0
            self._control_step(trigger_ns)
            skipped = schedule.skip_to(clock.monotonic_s())
            if skipped:
                with self.lock:
                    reports = self.logic.missed(skipped)
                for report in reports:  # one status per control tick, served or not
                    self._publish_status(report)
            schedule.shift(phase.observe(wait_s))

    def _control_step(self, trigger_ns: int) -> None:
        """One control step; its status says when its trigger sample arrived and when it began (where the
        latency beyond the solve goes: ``htmpc-stack bench``)."""
        with self.lock:
            start_ns = self.now_ns()
            job = self.logic.begin_step(self._inputs(), start_ns)
        if isinstance(job, StatusReport):
            self._publish_status(job)
            return
        outcome = self.logic.solve(job)  # outside the lock: the command loop goes on meanwhile
        with self.lock:
            output = self.logic.finish_step(job, outcome, self.now_ns())
            if output.command is not None:
                self._publish_command(output.command)
        self._publish_status(replace(output.status, trigger_received_ns=trigger_ns, step_start_ns=start_ns))

    def _arm_arrived_since(self, due_s: float) -> bool:
        """An arm joint state arrived at or after ``due_s`` [s, monotonic], or the node is closing; under the
        arrival condition."""
        return self._arm_arrival_s >= due_s or self._closing

    def _set_realtime_priority(self) -> None:
        priority = self.config.realtime_priority
        if priority is None:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: this thread, on Linux
        except (AttributeError, OSError) as error:
            self._log.warning("control thread: SCHED_FIFO priority %d not allowed (%s); normal scheduling",
                              priority, error)
        else:
            self._log.info("control thread: SCHED_FIFO priority %d", priority)
