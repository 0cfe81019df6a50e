"""The controller process: HTMPC on the measured state, joint and base velocity commands at 100 Hz.

Run as ``python -m htmpc.node --profile profiles/sim.yaml``.

Inputs:   state/base/pose (BasePose, mocap), state/arm/joints (ArmJointState), state/base/odom
          (BaseOdometry, body-frame twist), plan/tasks (TaskWindow).
Outputs:  cmd/arm/joint_velocity (ArmJointVelocityCommand) and cmd/base/twist (BaseTwistCommand, body
          frame) every loop tick; ctrl/status (ControllerStatus) after every control step.
Rates:    the loop (``rate_hz``, 100 Hz) interpolates the commands from the newest plan
          (:meth:`Plan.velocity_command`); every ``1 / control_rate_hz`` (0.1 s) it hands one HTMPC step
          to a worker thread and collects the plan on a later tick, so it never waits on a solve.
Latency:  the worker starts the solve as soon as an arm joint state arrives after the control tick is due
          (a cheap subscription hook wakes it; nothing is solved on Zenoh's threads), on the newest state,
          and publishes the new plan's first command the moment the solve returns; the loop then
          interpolates the following ones. Commands and ControllerStatus carry ``source_stamp_ns``, the
          stamp of the newest state sample behind the plan; a lock orders the two threads' commands.

Safety: missing or stale state (older than ``state_timeout_s``), a state the controller rejects and a
plan older than ``plan_timeout_s`` command zero and report ``degraded``; no window or an empty one brakes
to rest within the acceleration bounds. Shutdown commands zero first. The drivers' watchdog remains the
last line of defence.
"""

from __future__ import annotations

import logging
import math
import re
import sys
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from htmpc.config import HTMPCConfig
from htmpc.controller import HTMPC, StepResult
from htmpc.errors import InputError
from htmpc.node_convert import command_fields, state_vector, tasks_from_window
from htmpc.params import RobotLimits
from htmpc.plan import Plan, stopping_plan
from htmpc.tasks import TrackingTask
from htmpc_stack.launch import node_main
from htmpc_stack.messages import (
    ARM_DOF,
    ArmJointState,
    ArmJointVelocityCommand,
    BaseOdometry,
    BasePose,
    BaseTwistCommand,
    ControllerStatus,
    Task,
    TaskWindow,
)
from htmpc_stack.node import Latest, Node, NodeConfig, TickSchedule

MAX_STATUS_TEXT = 200
"""Longest fallback reason a ControllerStatus carries [characters]."""
SHUTDOWN_FLUSH_S = 0.05
"""Time given to the transport to send the final zero commands before the session closes [s]."""
MAX_SOLVE_TIME_MS = 60_000.0
"""Largest solve time a ControllerStatus carries [ms]; a longer one is reported as this."""
ZERO_ARM = (0.0,) * ARM_DOF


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
        prepare: task-kind windows compiled before the node announces itself; each one covers its
            prefixes, so the default covers ("ee",), ("base",), ("ee", "base") and ("base", "ee").
    """

    name: str = "htmpc"
    rate_hz: float = 100.0
    control_rate_hz: float = 10.0
    state_timeout_s: float = 0.2
    plan_timeout_s: float = 0.5
    base_speed_limit_m_s: float | None = None
    prepare: tuple[tuple[str, ...], ...] = (("ee", "base"), ("base", "ee"))

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("control_rate_hz", "state_timeout_s", "plan_timeout_s"):
            _check_positive(name, getattr(self, name))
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


def _check_positive(name: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < float("inf"):
        raise ValueError(f"{name} {value!r}: expected a finite number > 0")


def _status_text(text: str) -> str:
    """``text`` as a ControllerStatus string: no control characters, at most MAX_STATUS_TEXT long."""
    return re.sub(r"[\x00-\x1f]", " ", text)[:MAX_STATUS_TEXT]


@dataclass(frozen=True)
class _Solved:
    """A finished control step: the controller's result, or the input error that stopped it."""

    window_ids: tuple[str, ...]
    result: StepResult | None
    error: InputError | None
    wall_s: float
    """Wall time of the step [s]."""
    source_stamp_ns: int = 0
    """Newest stamp of the state samples the step ran on [ns, stack clock]; 0 if it did not run."""
    skipped: str | None = None
    """Why the step did not run (no fresh state), or None."""


class _Faults:
    """Why the node commands zero, by cause (``state``, ``input``, ``plan``); logs each change once."""

    def __init__(self, log: logging.Logger) -> None:
        self._log = log
        self._active: dict[str, str] = {}

    def set(self, cause: str, detail: str | None, level: int = logging.WARNING) -> None:
        """Raise (``detail`` given, logged at ``level`` if new) or clear (None) the fault of ``cause``."""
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
        return next((f"{cause}: {detail}" for cause, detail in self._active.items()), None)


class HTMPCNode(Node):
    """The controller node (see the module docstring).

    The controller is built and its level problems compiled (cached on disk) before the node opens its
    session, so its liveliness token appears only once it can solve without compiling.
    """

    def __init__(self, config: HTMPCNodeConfig) -> None:
        controller = HTMPC(config.controller_config())
        for kinds in config.prepare:
            controller.prepare(kinds)
        super().__init__(config)
        self.config: HTMPCNodeConfig = config
        self._controller = controller
        self._limits = controller.config.limits
        self._epoch_ns = self.now_ns()
        keys = self.keys
        self._pose = self.subscribe(keys.state_base_pose, BasePose)
        self._state_arrived = threading.Condition()
        self._arm_arrival_s = -math.inf  # monotonic arrival of the newest arm joint state, under the condition
        self._closing = False  # set once on shutdown: the worker then neither waits nor publishes
        self._arm = self.subscribe(keys.state_arm_joints, ArmJointState, self._on_arm_state)
        self._odom = self.subscribe(keys.state_base_odom, BaseOdometry)
        self._window_in = self.subscribe(keys.plan_tasks, TaskWindow)
        self._arm_cmd = self.publisher(keys.cmd_arm_joint_velocity, ArmJointVelocityCommand, express=True)
        self._base_cmd = self.publisher(keys.cmd_base_twist, BaseTwistCommand, express=True)
        self._status_out = self.publisher(keys.ctrl_status, ControllerStatus)
        self._solver = ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"{config.name}-solve")
        self._pending: Future[_Solved] | None = None
        self._pending_since = 0.0
        self._control: TickSchedule | None = None
        self._command_lock = threading.Lock()  # orders the loop's and the worker's commands and plan hand-over
        self._plan: Plan | None = None
        self._plan_source_ns = 0
        self._state_stamp_ns = 0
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

    # ----------------------------------------------------------------------------------------------
    @property
    def rejected_inputs(self) -> int:
        """Valid messages the controller could not use (a state outside its bounds, an unreachable task)."""
        return self._rejected_inputs

    @property
    def fallback_count(self) -> int:
        """Control steps not served by a fresh HTMPC solution, since start."""
        return self._fallbacks

    def degraded(self) -> bool:
        """A fault is active, or a fallback happened since the last NodeStatus."""
        fell_back = self._fallbacks != self._fallbacks_reported
        self._fallbacks_reported = self._fallbacks
        return fell_back or self._active_faults.current is not None

    def step(self) -> None:
        now = time.monotonic()
        t = self._time()
        self._collect()
        x = self._measure()
        self._read_window()
        if self._control is None:
            self._control = TickSchedule(1.0 / self.config.control_rate_hz, now)
        # The control tick is taken on the loop tick nearest its due time (not the one after: up to a loop
        # period late); the worker still waits for a state sample that arrives after it is due.
        if now >= self._control.due_s - 0.5 / self.config.rate_hz:
            due_s = self._control.due_s
            self._control.done(now)
            self._control_tick(t, x, due_s)
        self._command(t, x)

    def on_shutdown(self) -> None:
        with self._command_lock:
            self._closing = True
            self._publish_zero()
        with self._state_arrived:
            self._state_arrived.notify_all()
        self._solver.shutdown(wait=True, cancel_futures=True)
        with self._command_lock:
            self._publish_zero()  # again, now that no solve can follow it
        time.sleep(SHUTDOWN_FLUSH_S)  # let the transport send it before the session closes

    # ----------------------------------------------------------------------------------------------
    def _on_arm_state(self, _message: ArmJointState) -> None:
        """Zenoh thread: note the arrival and wake a worker waiting for a fresh state; nothing else."""
        with self._state_arrived:
            self._arm_arrival_s = time.monotonic()
            self._state_arrived.notify_all()

    def _snapshot(self) -> tuple[np.ndarray, int] | None:
        """The state x (18) and the newest input stamp [ns] if every input is present and fresh; any thread."""
        pose, arm, odom = self._pose.get(), self._arm.get(), self._odom.get()
        limit = self.config.state_timeout_s
        if pose is None or arm is None or odom is None or any(
                inbox.age_s() > limit for inbox in (self._pose, self._arm, self._odom)):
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
        stale = [name for name, inbox in inputs.items() if inbox.age_s() > limit]
        pose, arm, odom = self._pose.get(), self._arm.get(), self._odom.get()
        if stale or pose is None or arm is None or odom is None:
            if all(inputs[name].received == 0 for name in stale):  # start-up: not yet a failure
                self._active_faults.set("state", f"waiting for the first {', '.join(stale)}", logging.INFO)
            else:
                self._active_faults.set("state", f"no {', '.join(stale)} within {limit} s")
            return None
        self._active_faults.set("state", None)
        self._state_seen = True
        self._state_stamp_ns = max(pose.stamp_ns, arm.stamp_ns, odom.stamp_ns)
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
            self._rejected_inputs += 1
            self._fallback(f"rejected task window l_o={message.l_o} ({error}); keeping the previous window")
            return
        self._window, self._tasks = content, tasks
        self.log.info("task window l_o=%d: %s", message.l_o, [task.id for task in message.tasks])

    def _control_tick(self, t: float, x: np.ndarray | None, due_s: float) -> None:
        """Start the control step of the tick due at ``due_s`` [s, monotonic], or report why none starts."""
        if self._pending is not None:
            self._control_misses += 1
            self._report(time.monotonic() - self._pending_since, (), ())
        elif x is None:
            with self._command_lock:
                self._plan = None
            self._reset = True
            if self._state_seen:  # before the first state the robot is merely waiting, nothing failed
                self._fallback(self._active_faults.current or "no state")
            self._report(0.0, (), ())
        elif not self._tasks:
            cfg = self._controller.config
            with self._command_lock:
                self._plan = stopping_plan(x, t, cfg.dt, cfg.horizon, cfg.limits)
                self._plan_source_ns = self._state_stamp_ns
            self._reset = True
            self._report(0.0, (), ())
        else:
            ids = tuple(task.name for task in self._tasks)
            self._pending = self._solver.submit(self._solve, due_s, list(self._tasks), ids, self._reset)
            self._pending_since, self._reset = time.monotonic(), False

    def _solve(self, due_s: float, tasks: list[TrackingTask], ids: tuple[str, ...], reset: bool) -> _Solved:
        """One HTMPC step on the first state that arrives after ``due_s`` [s, monotonic] (waiting at most a
        control period for it), then the new plan's first command; runs on the worker thread, the only one
        that touches the controller."""
        with self._state_arrived:
            self._state_arrived.wait_for(lambda: self._arm_arrival_s >= due_s or self._closing,
                                         timeout=1.0 / self.config.control_rate_hz)
        snapshot = self._snapshot()
        if snapshot is None or self._closing:
            return _Solved(ids, None, None, 0.0, skipped="no fresh state for the control step")
        x, source_ns = snapshot
        if reset:
            self._controller.reset()
        t = self._time()
        start = time.perf_counter()
        try:
            result = self._controller.step(t, x, tasks)
        except InputError as error:
            return _Solved(ids, None, error, time.perf_counter() - start, source_ns)
        wall_s = time.perf_counter() - start
        with self._command_lock:
            if not self._closing:
                self._plan, self._plan_source_ns = result.plan, source_ns
                self._publish_plan(result.plan, self._time(), float(x[2]))
        return _Solved(ids, result, None, wall_s, source_ns)

    def _collect(self) -> None:
        """Take the plan of a finished control step and report it."""
        if self._pending is None or not self._pending.done():
            return
        solved = self._pending.result()  # an exception other than InputError is a bug: let it stop the node
        self._pending = None
        if solved.skipped is not None:
            with self._command_lock:
                self._plan = None
            self._reset = True
            self._fallback(solved.skipped)
            self._report(0.0, (), ())
            return
        if solved.result is None:
            self._rejected_inputs += 1
            with self._command_lock:
                self._plan = None
            self._reset = True
            self._active_faults.set("input", str(solved.error))
            self._fallback(f"rejected input: {solved.error}")
            self._report(solved.wall_s, (), ())
            return
        self._active_faults.set("input", None)  # the worker has already adopted the plan
        status = solved.result.status
        if status.fallback is not None:
            self._fallback(status.message)
        self._report(solved.wall_s, solved.window_ids, tuple(level.error for level in status.levels),
                     solved.source_stamp_ns)

    def _command(self, t: float, x: np.ndarray | None) -> None:
        """Publish the velocity command of the newest plan at ``t`` [s], or zero."""
        with self._command_lock:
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
        self._fallbacks += 1
        self._last_fallback = _status_text(reason)

    def _report(self, solve_s: float, window_ids: tuple[str, ...], errors: tuple[float, ...],
                source_stamp_ns: int = 0) -> None:
        self._status_out.publish(
            solve_time_ms=min(1e3 * solve_s, MAX_SOLVE_TIME_MS),
            window_ids=window_ids,
            task_errors_m=errors,
            fallback_count=self._fallbacks,
            last_fallback=self._last_fallback,
            deadline_misses=self._control_misses,
            source_stamp_ns=source_stamp_ns,
        )



def main(argv: list[str] | None = None) -> int:
    return node_main("HTMPC controller node: task window and state in, velocity commands out.", "htmpc",
                     HTMPCNodeConfig, HTMPCNode, argv)


if __name__ == "__main__":
    sys.exit(main())
