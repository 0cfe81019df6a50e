"""The controller process: HTMPC on the measured state, joint and base velocity commands at 100 Hz.

Run as ``python -m htmpc.node --profile profiles/sim.yaml``.

Inputs:   state/base/pose (BasePose, mocap), state/arm/joints (ArmJointState), state/base/odom
          (BaseOdometry, body-frame twist), plan/tasks (TaskWindow).
Outputs:  cmd/arm/joint_velocity (ArmJointVelocityCommand) and cmd/base/twist (BaseTwistCommand, body
          frame) every loop tick; ctrl/status (ControllerStatus) after every control step.
Rates:    the loop (``rate_hz``, 100 Hz) interpolates the commands from the newest plan
          (:meth:`Plan.velocity_command`). A control thread runs one HTMPC step every
          ``1 / control_rate_hz`` (0.1 s) on a fixed grid, so the loop never waits on a solve.
Latency:  at each control tick the thread waits for the first arm joint state that arrives after the tick
          is due (a cheap subscription hook wakes it; nothing is solved on Zenoh's threads), solves on the
          newest state and publishes the new plan's first command the moment the solve returns. A phase
          lock moves the grid so that this sample arrives just after the tick (the wait is then a
          millisecond, or the few ms by which the control and arm periods beat); a sample later than
          ``state_wait_s`` is not waited for. A control step that overruns skips the ticks it overran:
          each is a deadline miss, counted in the status.
          ``realtime_priority`` runs the control thread under SCHED_FIFO where the system allows it.
          Commands and ControllerStatus carry ``source_stamp_ns``, the stamp of the newest state sample
          behind the plan; a lock orders the two threads' commands.
Lockstep: with ``lockstep: true`` (and simplant, drivers, mocap and planner in lockstep) the node drives
          simulated time: for each instant t (every ``1 / rate_hz`` of simulated time) it waits until the
          arm joint state and odometry stamped t, the pose transmitted at t and the planner's window
          stamped t have arrived, commands (and solves, every ``rate_hz / control_rate_hz`` instants, in
          line), then asks the plant to step once the commands stamped t have reached it. Nothing then
          depends on wall time, so two runs are identical. Simulated time starts with the first window.

Safety: missing or stale state (older than ``state_timeout_s``), a state the controller rejects and a
plan older than ``plan_timeout_s`` command zero and report ``degraded``; no window or an empty one brakes
to rest within the acceleration bounds. Shutdown commands zero first. The drivers' watchdog remains the
last line of defence.
"""

from __future__ import annotations

import logging
import math
import os
import re
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np

from htmpc.config import HTMPCConfig
from htmpc.controller import HTMPC
from htmpc.errors import InputError
from htmpc.node_convert import command_fields, state_vector, tasks_from_window
from htmpc.params import NQ, RobotLimits
from htmpc.plan import Plan, stopping_plan
from htmpc.tasks import TrackingTask
from htmpc_stack.launch import node_main
from htmpc_stack.lockstep import state_instant
from htmpc_stack.messages import (
    ARM_DOF,
    ArmJointState,
    ArmJointVelocityCommand,
    BaseOdometry,
    BasePose,
    BaseTwistCommand,
    ControllerStatus,
    PlantStepRequest,
    Task,
    TaskWindow,
)
from htmpc_stack.node import Latest, Node, NodeConfig, PhaseLock, TickSchedule

MAX_STATUS_TEXT = 200
"""Longest fallback reason a ControllerStatus carries [characters]."""
SHUTDOWN_FLUSH_S = 0.05
"""Time given to the transport to send the final zero commands before the session closes [s]."""
MAX_SOLVE_TIME_MS = 60_000.0
"""Largest solve time a ControllerStatus carries [ms]; a longer one is reported as this."""
ZERO_ARM = (0.0,) * ARM_DOF
PHASE_TARGET_S = 0.001
"""Phase lock: the arm sample a control tick waits for should arrive this long after the tick [s]."""
PHASE_TOLERANCE_S = 0.0015
"""Phase lock: waits within this of the target need no correction [s]."""
NS_PER_S = 1_000_000_000
LOCKSTEP_POLL_S = 0.05
"""Lockstep: longest single wait for inputs before checking for shutdown again [s]."""


@dataclass(frozen=True, kw_only=True)
class HTMPCNodeConfig(NodeConfig):
    """The controller node's ``settings``; every field has a default, so ``settings: {}`` works.

    Attributes:
        rate_hz: command loop rate [Hz] (paper: 100).
        control_rate_hz: HTMPC steps per second [Hz] (paper: 10).
        state_timeout_s: a state input older than this stops the robot [s].
        plan_timeout_s: a plan older than this is no longer followed [s] (a solve that does not return).
        base_speed_limit_m_s: planar base speed bound of the controller [m/s]; None keeps the robot's
            (1.1). The delivery demo uses 0.5.
        prepare: task-kind windows compiled and solved once before the node announces itself (so the first
            control step on such a window does no set-up); each one covers its
            prefixes, so the default covers ("ee",), ("base",), ("ee", "base") and ("base", "ee").
        state_wait_s: longest a control tick waits for a fresh arm joint state [s] (at most half a control
            period); a later one (a stalled stream) is not waited for: the step runs on the newest state.
        realtime_priority: SCHED_FIFO priority (1..99) of the control thread, as robot control loops
            usually run; needs the privilege (root or CAP_SYS_NICE, or an rtprio limit), else a warning
            and normal scheduling. None: normal scheduling.
        velocity_state: the joint and base velocities the controller starts each plan from:
            ``commanded`` (default) the current plan's command at that instant, so that a new plan continues
            the command without a jump (the drivers' velocity servos lag their commands; a plan started
            from the measured velocity would step the command back at every re-plan); ``measured`` the
            arm's and odometry's velocities. Positions are always measured; without a current plan the
            measured velocities are used.
        lockstep: drive the lockstep plant in simulated time (see the module docstring).
        lockstep_wait_s: lockstep: wall time to wait for the inputs of an instant before going on with
            the newest ones, with a warning (a peer that died) [s].
    """

    name: str = "htmpc"
    rate_hz: float = 100.0
    control_rate_hz: float = 10.0
    state_timeout_s: float = 0.2
    plan_timeout_s: float = 0.5
    base_speed_limit_m_s: float | None = None
    prepare: tuple[tuple[str, ...], ...] = (("ee", "base"), ("base", "ee"))
    state_wait_s: float = 0.006
    realtime_priority: int | None = None
    velocity_state: str = "commanded"
    lockstep: bool = False
    lockstep_wait_s: float = 5.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("control_rate_hz", "state_timeout_s", "plan_timeout_s", "state_wait_s", "lockstep_wait_s"):
            _check_positive(name, getattr(self, name))
        priority = self.realtime_priority
        if priority is not None and (isinstance(priority, bool) or not isinstance(priority, int)
                                     or not 1 <= priority <= 99):
            raise ValueError(f"realtime_priority {priority!r}: expected an integer 1..99 or null")
        if self.velocity_state not in ("commanded", "measured"):
            raise ValueError(f"velocity_state {self.velocity_state!r}: expected 'commanded' or 'measured'")
        if not isinstance(self.lockstep, bool):
            raise ValueError(f"lockstep {self.lockstep!r}: expected true or false")
        if self.lockstep:
            ratio = self.rate_hz / self.control_rate_hz
            step_ns = NS_PER_S / self.rate_hz
            if abs(ratio - round(ratio)) > 1e-9 or abs(step_ns - round(step_ns)) > 1e-6:
                raise ValueError(f"lockstep: rate_hz {self.rate_hz} must be a whole multiple of control_rate_hz "
                                 f"{self.control_rate_hz} and its period a whole number of nanoseconds")
        if self.base_speed_limit_m_s is not None:
            _check_positive("base_speed_limit_m_s", self.base_speed_limit_m_s)
        if self.control_rate_hz > self.rate_hz:
            raise ValueError(f"control_rate_hz {self.control_rate_hz} exceeds the loop rate_hz {self.rate_hz}")
        if self.plan_timeout_s <= 1.0 / self.control_rate_hz:
            raise ValueError(f"plan_timeout_s {self.plan_timeout_s} must exceed the control period "
                             f"{1.0 / self.control_rate_hz} s")
        prepare = tuple(tuple(kinds) for kinds in self.prepare)
        for kinds in prepare:
            if not kinds or any(kind not in HTMPC.KINDS for kind in kinds):
                raise ValueError(f"prepare: {list(kinds)} is not a non-empty list of {sorted(HTMPC.KINDS)}")
        object.__setattr__(self, "prepare", prepare)

    def controller_config(self) -> HTMPCConfig:
        """The controller's parameters: the authors' defaults with this node's base speed bound."""
        limits = RobotLimits()
        if self.base_speed_limit_m_s is not None:
            limits = limits.with_base_speed(self.base_speed_limit_m_s)
        return HTMPCConfig(limits=limits)

    @property
    def instant_ns(self) -> int:
        """Lockstep: simulated time between two instants, one loop period [ns]."""
        return round(NS_PER_S / self.rate_hz)

    @property
    def instants_per_control_step(self) -> int:
        """Lockstep: instants from one control step to the next."""
        return round(self.rate_hz / self.control_rate_hz)


def _check_positive(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < float("inf"):
        raise ValueError(f"{name} {value!r}: expected a finite number > 0")


def _status_text(text: str) -> str:
    """``text`` as a ControllerStatus string: no control characters, at most MAX_STATUS_TEXT long."""
    return re.sub(r"[\x00-\x1f]", " ", text)[:MAX_STATUS_TEXT]


class _Faults:
    """Why the node commands zero, by cause (``state``, ``input``, ``plan``); logs each change once."""

    def __init__(self, log: logging.Logger) -> None:
        self._log = log
        self._active: dict[str, str] = {}
        self._lock = threading.Lock()  # the loop and the control thread both raise faults

    def set(self, cause: str, detail: str | None, level: int = logging.WARNING) -> None:
        """Raise (``detail`` given, logged at ``level`` if new) or clear (None) the fault of ``cause``."""
        with self._lock:
            if detail is None:
                if self._active.pop(cause, None) is not None:
                    self._log.info("%s fault cleared", cause)
                return
            if cause not in self._active:
                self._log.log(level, "%s fault: %s; commanding zero", cause, detail)
            self._active[cause] = detail

    @property
    def current(self) -> str | None:
        """The first active fault, as ``cause: detail``, or None."""
        with self._lock:
            return next((f"{cause}: {detail}" for cause, detail in self._active.items()), None)


class HTMPCNode(Node):
    """The controller node (see the module docstring).

    The controller is built and its level problems compiled (cached on disk) before the node opens its
    session, so its liveliness token appears only once it can solve without compiling.
    """

    def __init__(self, config: HTMPCNodeConfig) -> None:
        controller = HTMPC(config.controller_config())
        for kinds in config.prepare:
            controller.warm_up(kinds)
        self._instant_ns = 0  # lockstep: the simulated instant being served [ns]; the node's clock
        super().__init__(config)
        self.config: HTMPCNodeConfig = config
        self._controller = controller
        self._limits = controller.config.limits
        self._epoch_ns = 0 if config.lockstep else self.now_ns()
        self._lock = threading.Lock()  # plan, window and counters, shared by the loop and the control thread
        self._inputs = threading.Condition()  # input arrivals (and shutdown) wake the control thread
        self._arm_arrival_s = -math.inf  # monotonic arrival of the newest arm joint state, under the condition
        self._closing = False  # set once on shutdown: the control thread then neither waits nor publishes
        keys = self.keys
        wake = self._on_input
        self._pose = self.subscribe(keys.state_base_pose, BasePose, wake)
        self._arm = self.subscribe(keys.state_arm_joints, ArmJointState, self._on_arm_state)
        self._odom = self.subscribe(keys.state_base_odom, BaseOdometry, wake)
        self._window_in = self.subscribe(keys.plan_tasks, TaskWindow, wake)
        self._arm_cmd = self.publisher(keys.cmd_arm_joint_velocity, ArmJointVelocityCommand, express=True)
        self._base_cmd = self.publisher(keys.cmd_base_twist, BaseTwistCommand, express=True)
        self._status_out = self.publisher(keys.ctrl_status, ControllerStatus)
        self._plan: Plan | None = None
        self._plan_source_ns = 0
        self._reset = True
        self._window: tuple[int, tuple[Task, ...]] | None = None
        self._rejected_window: tuple[int, tuple[Task, ...]] | None = None
        self._tasks: list[TrackingTask] = []
        self._state_seen = False
        self._active_faults = _Faults(self.log)
        self._fallbacks = 0
        self._fallbacks_reported = 0
        self._last_fallback: str | None = None
        self._rejected_inputs = 0
        self._control_misses = 0
        self._control_thread: threading.Thread | None = None
        self._control_error: BaseException | None = None
        if config.lockstep:
            self.paced = False
            self._step_requests = self.publisher(keys.plant_step_request, PlantStepRequest, express=True)
            self._next_instant_ns: int | None = None  # the instant whose inputs the node waits for
            self._instants = 0  # instants stepped since simulated time started
            self._announced_wait = False

    # ----------------------------------------------------------------------------------------------
    @property
    def rejected_inputs(self) -> int:
        """Valid messages the controller could not use (a state outside its bounds, an unreachable task)."""
        return self._rejected_inputs

    @property
    def fallback_count(self) -> int:
        """Control steps not served by a fresh HTMPC solution, since start."""
        return self._fallbacks

    def now_ns(self) -> int:
        """Stack clock: simulated time (the instant being served) in lockstep, wall time otherwise [ns]."""
        return self._instant_ns if self.config.lockstep else time.time_ns()

    def degraded(self) -> bool:
        """A fault is active, or a fallback happened since the last NodeStatus."""
        with self._lock:
            fell_back = self._fallbacks != self._fallbacks_reported
            self._fallbacks_reported = self._fallbacks
        return fell_back or self._active_faults.current is not None

    def step(self) -> None:
        if self.config.lockstep:
            self._lockstep_instant()
            return
        if self._control_error is not None:
            raise RuntimeError("the control thread failed; stopping") from self._control_error
        if self._control_thread is None:
            self._control_thread = threading.Thread(target=self._control_loop, name=f"{self.config.name}-control",
                                                    daemon=True)
            self._control_thread.start()
        t = self._time()
        x = self._measure()
        self._read_window()
        self._command(t, x)

    def on_shutdown(self) -> None:
        with self._lock:
            self._closing = True
            self._publish_zero()
        with self._inputs:
            self._inputs.notify_all()
        if self._control_thread is not None:
            self._control_thread.join()
        with self._lock:
            self._publish_zero()  # again, now that no solve can follow it
        time.sleep(SHUTDOWN_FLUSH_S)  # let the transport send it before the session closes

    # ----------------------------------------------------------------------------------------------
    def _on_arm_state(self, _message: ArmJointState) -> None:
        """Zenoh thread: note the arrival and wake a waiting control step; nothing else."""
        with self._inputs:
            self._arm_arrival_s = time.monotonic()
            self._inputs.notify_all()

    def _on_input(self, _message: object) -> None:
        """Zenoh thread: wake a lockstep instant waiting for its inputs."""
        if self.config.lockstep:
            with self._inputs:
                self._inputs.notify_all()

    def _snapshot(self) -> tuple[np.ndarray, int] | None:
        """The state x (18) and the newest input stamp [ns] if every input is present (and, in real time,
        fresh); any thread."""
        pose, arm, odom = self._pose.get(), self._arm.get(), self._odom.get()
        if pose is None or arm is None or odom is None:
            return None
        limit = self.config.state_timeout_s
        if not self.config.lockstep and any(inbox.age_s() > limit for inbox in (self._pose, self._arm, self._odom)):
            return None
        return state_vector(pose, arm, odom), max(pose.stamp_ns, arm.stamp_ns, odom.stamp_ns)

    # ----------------------------------------------------------------------------------------------
    def _time(self) -> float:
        """Controller time: seconds since the node's epoch on the stack clock [s]."""
        return (self.now_ns() - self._epoch_ns) * 1e-9

    def _measure(self) -> np.ndarray | None:
        """The state x (18) from the newest inputs, or None (and a state fault) if any is missing or stale."""
        limit = self.config.state_timeout_s
        inputs: dict[str, Latest[Any]] = {"base pose": self._pose, "arm joints": self._arm, "base odometry": self._odom}
        stale = [name for name, inbox in inputs.items()
                 if inbox.get() is None or (not self.config.lockstep and inbox.age_s() > limit)]
        pose, arm, odom = self._pose.get(), self._arm.get(), self._odom.get()
        if stale or pose is None or arm is None or odom is None:
            if all(inputs[name].received == 0 for name in stale):  # start-up: not yet a failure
                self._active_faults.set("state", f"waiting for the first {', '.join(stale)}", logging.INFO)
            else:
                self._active_faults.set("state", f"no {', '.join(stale)} within {limit} s")
            return None
        self._active_faults.set("state", None)
        self._state_seen = True
        return state_vector(pose, arm, odom)

    def _read_window(self) -> None:
        """Adopt a new task window; one the controller cannot use is rejected and the previous one kept."""
        message = self._window_in.get()
        if message is None:
            return
        content = (message.l_o, message.tasks)
        if content == self._window or content == self._rejected_window:
            return
        try:
            tasks = tasks_from_window(message, self._epoch_ns, self._limits)
        except InputError as error:
            self._rejected_window = content
            with self._lock:
                self._rejected_inputs += 1
            self._fallback(f"rejected task window l_o={message.l_o} ({error}); keeping the previous window")
            return
        with self._lock:
            self._window, self._tasks = content, tasks
        self.log.info("task window l_o=%d: %s", message.l_o, [task.id for task in message.tasks])

    # Real time: the control thread. ------------------------------------------------------------------
    def _control_loop(self) -> None:
        """The control thread: one control step per tick of a phase-locked grid; the only user of the controller.

        An exception here is a bug: it is kept for the loop, which re-raises it and so stops the node
        (commanding zero on the way out) instead of running on without a controller.
        """
        try:
            self._control_ticks()
        except BaseException as error:
            self._control_error = error
            raise

    def _control_ticks(self) -> None:
        self._set_realtime_priority()
        period_s = 1.0 / self.config.control_rate_hz
        schedule = TickSchedule(period_s, time.monotonic())
        phase = PhaseLock(PHASE_TARGET_S, PHASE_TOLERANCE_S)
        while True:
            with self._inputs:
                self._inputs.wait_for(lambda: self._closing, timeout=max(0.0, schedule.due_s - time.monotonic()))
                due_s = schedule.due_s
                # The first arm sample after the tick is due; one that is late (a stalled stream) is not
                # waited for beyond state_wait_s: the step then runs on the newest state there is.
                max_wait_s = min(self.config.state_wait_s, 0.5 * period_s)
                arrived = self._inputs.wait_for(partial(self._arm_arrived_since, due_s), timeout=max_wait_s)
                if self._closing:
                    return
                wait_s = self._arm_arrival_s - due_s if arrived else max_wait_s  # at least that
            self._control_step()
            skipped = schedule.skip_to(time.monotonic())
            if skipped:
                with self._lock:
                    self._control_misses += skipped
                for _ in range(skipped):  # one status per control tick, served or not
                    self._report(0.0, (), ())
            schedule.shift(phase.observe(wait_s))

    def _arm_arrived_since(self, due_s: float) -> bool:
        """An arm joint state arrived at or after ``due_s`` [s, monotonic], or the node is closing; under the
        input condition."""
        return self._arm_arrival_s >= due_s or self._closing

    def _set_realtime_priority(self) -> None:
        priority = self.config.realtime_priority
        if priority is None:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: this thread, on Linux
        except (AttributeError, OSError) as error:
            self.log.warning("control thread: SCHED_FIFO priority %d not allowed (%s); normal scheduling",
                             priority, error)
        else:
            self.log.info("control thread: SCHED_FIFO priority %d", priority)

    # Both modes: one control step. -----------------------------------------------------------------
    def _control_step(self) -> None:
        """One HTMPC step on the newest state and window, adopting and publishing its plan; or the reason
        why none ran (no state, no window, a rejected input), reported in the ControllerStatus."""
        with self._lock:
            tasks, ids, reset = list(self._tasks), tuple(task.name for task in self._tasks), self._reset
            self._reset = False
        snapshot = self._snapshot()
        if snapshot is None:
            with self._lock:
                self._plan, self._reset = None, True
            if self._state_seen:  # before the first state the robot is merely waiting, nothing failed
                self._fallback(self._active_faults.current or "no fresh state for the control step")
            self._report(0.0, (), ())
            return
        x, source_ns = snapshot
        t = self._time()
        if not tasks:
            cfg = self._controller.config
            with self._lock:
                self._plan = stopping_plan(x, t, cfg.dt, cfg.horizon, cfg.limits)
                self._plan_source_ns, self._reset = source_ns, True
            self._report(0.0, (), ())
            return
        if reset:
            self._controller.reset()
        elif self.config.velocity_state == "commanded":
            x[NQ:] = self._commanded_velocity(t, x[NQ:])
        start = time.perf_counter()
        try:
            result = self._controller.step(t, x, tasks)
        except InputError as error:
            wall_s = time.perf_counter() - start
            with self._lock:
                self._rejected_inputs += 1
                self._plan, self._reset = None, True
            self._active_faults.set("input", str(error))
            self._fallback(f"rejected input: {error}")
            self._report(wall_s, (), ())
            return
        wall_s = time.perf_counter() - start
        with self._lock:
            if not self._closing:
                self._plan, self._plan_source_ns = result.plan, source_ns
                self._publish_plan(result.plan, self._time(), float(x[2]))
        self._active_faults.set("input", None)
        status = result.status
        if status.fallback is not None:
            self._fallback(status.message)
        self._report(wall_s, ids, tuple(level.error for level in status.levels), source_ns)

    def _commanded_velocity(self, t: float, measured: np.ndarray) -> np.ndarray:
        """The current plan's velocity command at ``t`` [s] (model frame), or ``measured`` without a current plan."""
        with self._lock:
            plan = self._plan
        if plan is None or t - plan.t0 > self.config.plan_timeout_s:
            return measured
        return plan.velocity_command(t, self._limits)

    # Lockstep. ------------------------------------------------------------------------------------
    def _lockstep_instant(self) -> None:
        """Serve one simulated instant: wait for its inputs, command (and solve when due), step the plant."""
        instant_ns = self._await_instant()
        if instant_ns is None:
            return
        if self._next_instant_ns is None:
            self.log.info("lockstep: simulated time starts at t = %.3f s", instant_ns / NS_PER_S)
        self._instant_ns = instant_ns
        x = self._measure()
        self._read_window()
        if self._instants % self.config.instants_per_control_step == 0:
            self._control_step()
        self._command(self._time(), x)
        self._step_requests.publish(duration_ns=self.config.instant_ns, commands_stamp_ns=instant_ns)
        self._next_instant_ns = instant_ns + self.config.instant_ns
        self._instants += 1

    def _await_instant(self) -> int | None:
        """Lockstep: the instant [ns] once all its inputs are in, or None (stopping, or waiting for the first
        window: simulated time starts with the mission). Inputs that do not come within ``lockstep_wait_s``
        are replaced by the newest ones, with a warning."""
        if self._next_instant_ns is None:  # before simulated time starts: the plant's current instant
            if not self._announced_wait:
                self.log.info("lockstep: simulated time starts once the state and a task window are in")
                self._announced_wait = True
            arm = self._arm.get()
            if arm is None or not self._wait_inputs(partial(self._instant_ready, arm.stamp_ns), LOCKSTEP_POLL_S):
                time.sleep(LOCKSTEP_POLL_S if arm is None else 0.0)
                return None
            return arm.stamp_ns
        instant_ns = self._next_instant_ns
        if self._wait_inputs(partial(self._instant_ready, instant_ns), self.config.lockstep_wait_s):
            return instant_ns
        if self.stopping:
            return None
        self.log.warning("lockstep: the inputs of t = %.3f s are not all in after %g s (newest: %s); going on "
                         "with the newest inputs", instant_ns / NS_PER_S, self.config.lockstep_wait_s,
                         self._inputs_seen())
        return instant_ns

    def _wait_inputs(self, ready: Callable[[], bool], timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` [s] for ``ready()``; False at the timeout or as soon as the node stops."""
        deadline = time.monotonic() + timeout_s
        with self._inputs:
            while not ready():
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or self.stopping:
                    return False
                self._inputs.wait(min(remaining, LOCKSTEP_POLL_S))
        return True

    def _instant_ready(self, instant_ns: int) -> bool:
        """Lockstep: the state of ``instant_ns`` [ns] and the planner's window for it are in."""
        window = self._window_in.get()
        return (state_instant(self._arm.get(), self._odom.get(), self._pose.get()) == instant_ns
                and window is not None and window.stamp_ns == instant_ns)

    def _inputs_seen(self) -> str:
        """Lockstep diagnostics: the instants the newest inputs belong to [s]."""
        def seconds(stamp_ns: int | None) -> str:
            return "none" if stamp_ns is None else f"{stamp_ns / NS_PER_S:.3f} s"

        arm, odom, pose, window = self._arm.get(), self._odom.get(), self._pose.get(), self._window_in.get()
        return (f"arm joints {seconds(None if arm is None else arm.stamp_ns)}, "
                f"odometry {seconds(None if odom is None else odom.stamp_ns)}, "
                f"pose transmitted {seconds(None if pose is None else pose.transmit_stamp_ns)}, "
                f"window {seconds(None if window is None else window.stamp_ns)}")

    # Commands and status. ---------------------------------------------------------------------------
    def _command(self, t: float, x: np.ndarray | None) -> None:
        """Publish the velocity command of the newest plan at ``t`` [s], or zero."""
        with self._lock:
            plan, timeout = self._plan, self.config.plan_timeout_s
            age = t - plan.t0 if plan is not None else 0.0
            self._active_faults.set("plan", f"the newest plan is {age:.2f} s old" if age > timeout else None)
            if self._closing:
                return
            if x is None or plan is None or age > timeout:
                self._publish_zero()
                return
            self._publish_plan(plan, t, float(x[2]))

    def _publish_plan(self, plan: Plan, t: float, yaw: float) -> None:
        """Publish ``plan``'s command at ``t`` [s] for a base at ``yaw`` [rad]; the caller holds the lock."""
        qd, (vx, vy, wz) = command_fields(plan.velocity_command(t, self._limits), yaw)
        source = self._plan_source_ns
        self._arm_cmd.publish(qd=qd, source_stamp_ns=source)
        self._base_cmd.publish(vx=vx, vy=vy, wz=wz, source_stamp_ns=source)

    def _publish_zero(self) -> None:
        """Command zero; the caller holds the lock."""
        self._arm_cmd.publish(qd=ZERO_ARM)
        self._base_cmd.publish(vx=0.0, vy=0.0, wz=0.0)

    def _fallback(self, reason: str) -> None:
        with self._lock:
            self._fallbacks += 1
            self._last_fallback = _status_text(reason)

    def _report(self, solve_s: float, window_ids: tuple[str, ...], errors: tuple[float, ...],
                source_stamp_ns: int = 0) -> None:
        with self._lock:
            fallbacks, last, misses = self._fallbacks, self._last_fallback, self._control_misses
        self._status_out.publish(
            solve_time_ms=min(1e3 * solve_s, MAX_SOLVE_TIME_MS),
            window_ids=window_ids,
            task_errors_m=errors,
            fallback_count=fallbacks,
            last_fallback=last,
            deadline_misses=misses,
            source_stamp_ns=source_stamp_ns,
        )


def main(argv: list[str] | None = None) -> int:
    return node_main("HTMPC controller node: task window and state in, velocity commands out.", "htmpc",
                     HTMPCNodeConfig, HTMPCNode, argv)


if __name__ == "__main__":
    sys.exit(main())
