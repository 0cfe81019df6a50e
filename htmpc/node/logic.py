"""The controller node's logic: state and task window in, velocity commands and ControllerStatus out.

No bus, no clock, no threads: every call gets the time it runs at (``now_ns``, stack clock) and the inputs
(:class:`ControlInputs`); the caller serialises the calls. The runners (:mod:`htmpc.node.control_thread`
in real time, :mod:`htmpc.node.lockstep_control` in lockstep) feed it and publish what it returns.

A control step is three calls so that a real-time runner can solve outside its lock while the command
loop goes on: :meth:`ControlLogic.begin_step` (read the plan and window), :meth:`ControlLogic.solve`
(only the controller), :meth:`ControlLogic.finish_step` (adopt the plan); :meth:`ControlLogic.control_step`
does the three in line.

Safety: missing or stale state (older than ``state_timeout_s``), a state the controller rejects (NaN,
implausible), a plan older than ``plan_timeout_s`` and a hardware driver reporting a device fault (one part
of the robot stopped on its own: the rest stops too) command zero and report ``degraded``; no window or an
empty one brakes to rest within the acceleration bounds. A state outside the position bounds is planned
from (the plan leads back in; logged once per excursion), so the node recovers once the state is usable.
A new task window stamped more than ``max_window_age_s`` before or after the node's clock (simulated time in
lockstep) is not followed: the previous window is kept. After :meth:`ControlLogic.close` only zero is
commanded.

A second source on one of its inputs (the bus layer's evidence in :attr:`ControlInputs.source_conflict`: a
forged pose, odometry, joint state or task window beside the real one) holds the controller
(:class:`htmpc_stack.runtime.hold.OperatorHold`): it commands zero, solves nothing and adopts no window until an
operator resumes (``htmpc-stack plan resume``, counted in :attr:`ControlInputs.resumes`) with the second source
gone, so the robot never follows the forgery, not even after it stops.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from htmpc.controller import HTMPC, StepResult
from htmpc.errors import InputError
from htmpc.node.convert import command_fields, state_vector, tasks_from_window, yaw_near_reference
from htmpc.node.faults import Faults
from htmpc.params import NQ
from htmpc.plan import Plan, stopping_plan
from htmpc.tasks import TrackingTask
from htmpc_stack.messages import ARM_DOF, ArmJointState, BaseOdometry, BasePose, Task, TaskWindow
from htmpc_stack.runtime import Input, Now
from htmpc_stack.runtime.hold import OperatorHold

MAX_STATUS_TEXT = 200
"""Longest fallback reason a ControllerStatus carries [characters]."""
MAX_SOLVE_TIME_MS = 60_000.0
"""Largest solve time a ControllerStatus carries [ms]; a longer one is reported as this."""
ZERO_ARM = (0.0,) * ARM_DOF


@dataclass(frozen=True, kw_only=True)
class ControlSettings:
    """What the logic needs of the node's settings (:meth:`htmpc.node.config.HTMPCNodeConfig.control_settings`).

    state_timeout_s: a state input older than this stops the robot [s]. plan_timeout_s: a plan older than
    this is no longer followed [s]. velocity_state: ``commanded`` or ``measured``, the velocities each plan
    starts from. instants_per_control_step: command ticks per control step. max_window_age_s: a new task
    window stamped more than this before or after the node's clock is not followed [s].
    """

    state_timeout_s: float = 0.2
    plan_timeout_s: float = 0.5
    max_window_age_s: float = 0.5
    velocity_state: str = "commanded"
    instants_per_control_step: int = 10


@dataclass(frozen=True)
class ControlInputs:
    """The newest state messages and task window at one call, the hardware drivers that report a device
    fault now (driver name -> the fault in the device's words, from their NodeStatus), the evidence of a second
    source on an input (``source_conflict``, in words, or None) and the operator's resumes received so far."""

    pose: Input[BasePose]
    arm: Input[ArmJointState]
    odom: Input[BaseOdometry]
    window: TaskWindow | None = None
    device_faults: Mapping[str, str] = field(default_factory=dict)
    source_conflict: str | None = None
    resumes: int = 0


@dataclass(frozen=True)
class VelocityCommand:
    """The fields of one pair of commands: arm joint rates (6) [rad/s], the body-frame base twist (v_x, v_y,
    w_z) [m/s, rad/s] and the newest state stamp behind them [ns] (0: none, a zero command)."""

    qd: tuple[float, ...]
    twist: tuple[float, float, float]
    source_stamp_ns: int = 0

    @classmethod
    def zero(cls) -> VelocityCommand:
        return cls(ZERO_ARM, (0.0, 0.0, 0.0))


@dataclass(frozen=True)
class StatusReport:
    """The fields of one ControllerStatus."""

    solve_time_ms: float
    window_ids: tuple[str, ...]
    task_errors_m: tuple[float, ...]
    fallback_count: int
    last_fallback: str | None
    deadline_misses: int
    source_stamp_ns: int = 0
    trigger_received_ns: int = 0
    step_start_ns: int = 0

    def fields(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class ControlJob:
    """A control step ready to solve: controller time ``t`` [s], state ``x`` (18), the tasks."""

    t: float
    x: np.ndarray
    tasks: tuple[TrackingTask, ...]
    source_stamp_ns: int


@dataclass(frozen=True)
class StepOutput:
    """What a control step publishes: the new plan's first command (None: none) and its status."""

    command: VelocityCommand | None
    status: StatusReport


def _status_text(text: str) -> str:
    """``text`` as a ControllerStatus string: no control characters, at most MAX_STATUS_TEXT long."""
    return re.sub(r"[\x00-\x1f]", " ", text)[:MAX_STATUS_TEXT]


class ControlLogic:
    """The controller node's logic around a built :class:`HTMPC` (see the module docstring).

    ``epoch_ns`` [ns, stack clock] is controller time 0: the start in real time, 0 in lockstep.
    """

    def __init__(self, controller: HTMPC, config: ControlSettings, epoch_ns: int,
                 log: logging.Logger | None = None) -> None:
        self.config = config
        self.controller = controller
        self.epoch_ns = epoch_ns
        self._log = log or logging.getLogger(__name__)
        self._limits = controller.config.limits
        self._faults = Faults(self._log)
        self._plan: Plan | None = None
        self._plan_source_ns = 0
        self._reset = True
        self._window: tuple[int, tuple[Task, ...]] | None = None
        self._rejected_window: tuple[int, tuple[Task, ...]] | None = None
        self._stamp_rejected: tuple[int, int] | None = None  # (stamp, seq) of the window refused last for its stamp
        self._outside: tuple[int, ...] = ()  # joints of the newest state outside the position bounds
        self._tasks: list[TrackingTask] = []
        self._state_seen = False
        self._fallbacks = 0
        self._fallbacks_reported = 0
        self._last_fallback: str | None = None
        self._rejected_inputs = 0
        self._control_misses = 0
        self._closing = False
        self.hold = OperatorHold("the controller", self._log)

    # ----------------------------------------------------------------------------------------------
    @property
    def rejected_inputs(self) -> int:
        """Valid messages the controller could not use (a state outside its bounds, an unreachable task)."""
        return self._rejected_inputs

    @property
    def fallback_count(self) -> int:
        """Control steps not served by a fresh HTMPC solution, since start."""
        return self._fallbacks

    @property
    def plan(self) -> Plan | None:
        """The plan being followed, if any."""
        return self._plan

    @property
    def closing(self) -> bool:
        return self._closing

    def time_s(self, now_ns: int) -> float:
        """Controller time at ``now_ns`` [ns, stack clock]: seconds since the epoch [s]."""
        return (now_ns - self.epoch_ns) * 1e-9

    def degraded(self) -> bool:
        """A fault is active, or a fallback happened since the last call (once per NodeStatus)."""
        fell_back = self._fallbacks != self._fallbacks_reported
        self._fallbacks_reported = self._fallbacks
        return fell_back or self._faults.current is not None

    # The command loop. ------------------------------------------------------------------------------
    def tick(self, inputs: ControlInputs, now: Now) -> VelocityCommand | None:
        """One command tick: the newest plan's command at ``now`` or zero; None once closing (send nothing)."""
        x = self.observe(inputs, now.stamp_ns)
        return self.command(now.stamp_ns, x)

    def observe(self, inputs: ControlInputs, now_ns: int | None = None) -> np.ndarray | None:
        """Measure the state (None, and a state fault, if an input is missing or stale) and adopt a new window;
        ``now_ns`` [ns, stack clock]: a new window stamped more than ``max_window_age_s`` from it is refused
        (None: no stamp check)."""
        x = self._measure(inputs)
        if inputs.source_conflict is not None:
            self.hold.hold(f"a second source on its inputs: {inputs.source_conflict}")
        self.hold.take_resumes(inputs.resumes, None if inputs.source_conflict is None else
                               f"a second source on its inputs is still seen ({inputs.source_conflict})")
        self._faults.set("source", self.hold.detail, logging.ERROR)
        if self.hold.reason is None:  # holding: not even a window is adopted
            self._read_window(inputs.window, now_ns)
        faults = "; ".join(f"{name}: {fault}" for name, fault in sorted(inputs.device_faults.items()))
        self._faults.set("device", faults or None, logging.ERROR)
        return None if faults or self.hold.reason is not None else x

    def command(self, now_ns: int, x: np.ndarray | None) -> VelocityCommand | None:
        """The velocity command of the newest plan at ``now_ns`` for the state ``x``, or zero; None once closing."""
        plan, timeout = self._plan, self.config.plan_timeout_s
        t = self.time_s(now_ns)
        age = t - plan.t0 if plan is not None else 0.0
        self._faults.set("plan", f"the newest plan is {age:.2f} s old" if age > timeout else None)
        if self._closing:
            return None
        if x is None or plan is None or age > timeout:
            return VelocityCommand.zero()
        return self._plan_command(plan, t, float(x[2]))

    def close(self) -> VelocityCommand:
        """Shutdown: from now on nothing but this zero command."""
        self._closing = True
        return VelocityCommand.zero()

    # A control step. -------------------------------------------------------------------------------
    def control_step(self, inputs: ControlInputs, now_ns: int) -> StepOutput:
        """One HTMPC step at ``now_ns`` on the newest state and window, in line."""
        job = self.begin_step(inputs, now_ns)
        if isinstance(job, StatusReport):
            return StepOutput(None, job)
        return self.finish_step(job, self.solve(job), now_ns)

    def begin_step(self, inputs: ControlInputs, now_ns: int) -> ControlJob | StatusReport:
        """Start a control step: the job to solve, or the status of a step that needs no solve (no fresh state:
        the plan is dropped; no tasks: a stopping plan)."""
        tasks, reset = tuple(self._tasks), self._reset
        self._reset = False
        snapshot = self._snapshot(inputs)
        if snapshot is None:
            self._plan, self._reset = None, True
            if self._state_seen:  # before the first state the robot is merely waiting, nothing failed
                self._fallback(self._faults.current or "no fresh state for the control step")
            return self._report(0.0, (), ())
        x, source_ns = snapshot
        t = self.time_s(now_ns)
        x[2] = yaw_near_reference(float(x[2]), tasks, t)  # a heading task: the yaw on its reference's branch
        self._note_bounds(x)
        if not tasks:
            cfg = self.controller.config
            self._plan = stopping_plan(x, t, cfg.dt, cfg.horizon, cfg.limits)
            self._plan_source_ns, self._reset = source_ns, True
            return self._report(0.0, (), ())
        if reset:
            self.controller.reset()
        elif self.config.velocity_state == "commanded":
            x[NQ:] = self._commanded_velocity(t, x[NQ:])
        return ControlJob(t, x, tasks, source_ns)

    def solve(self, job: ControlJob) -> StepResult | InputError:
        """The HTMPC step of ``job`` (uses the controller only: may run while :meth:`command` is called)."""
        try:
            return self.controller.step(job.t, job.x, list(job.tasks))
        except InputError as error:
            return error

    def finish_step(self, job: ControlJob, outcome: StepResult | InputError, now_ns: int) -> StepOutput:
        """Adopt the solved plan (its first command at ``now_ns``, after the solve) or the rejection."""
        if isinstance(outcome, InputError):
            self._rejected_inputs += 1
            self._plan, self._reset = None, True
            self._faults.set("input", str(outcome))
            self._fallback(f"rejected input: {outcome}")
            return StepOutput(None, self._report(0.0, (), ()))
        command = None
        if not self._closing:
            self._plan, self._plan_source_ns = outcome.plan, job.source_stamp_ns
            command = self._plan_command(outcome.plan, self.time_s(now_ns), float(job.x[2]))
        self._faults.set("input", None)
        status = outcome.status
        if status.fallback is not None:
            self._fallback(status.message)
        ids = tuple(task.name for task in job.tasks)
        errors = tuple(level.error for level in status.levels)
        return StepOutput(command, self._report(status.solve_time, ids, errors, job.source_stamp_ns))

    def missed(self, ticks: int) -> list[StatusReport]:
        """Control ticks skipped because a step overran: each a deadline miss, each with a status."""
        self._control_misses += ticks
        return [self._report(0.0, (), ()) for _ in range(ticks)]

    # ----------------------------------------------------------------------------------------------
    def _fresh(self, inputs: ControlInputs) -> dict[str, bool]:
        limit = self.config.state_timeout_s
        return {"base pose": inputs.pose.fresh(limit), "arm joints": inputs.arm.fresh(limit),
                "base odometry": inputs.odom.fresh(limit)}

    def _snapshot(self, inputs: ControlInputs) -> tuple[np.ndarray, int] | None:
        """The state x (18) and the newest input stamp [ns] if every input is present and fresh."""
        pose, arm, odom = inputs.pose.message, inputs.arm.message, inputs.odom.message
        if pose is None or arm is None or odom is None or not all(self._fresh(inputs).values()):
            return None
        if inputs.device_faults:  # a driver's device does not execute commands: the whole robot stops
            return None
        if inputs.source_conflict is not None or self.hold.reason is not None:  # a forged input: no plan from it
            return None
        return state_vector(pose, arm, odom), max(pose.stamp_ns, arm.stamp_ns, odom.stamp_ns)

    def _measure(self, inputs: ControlInputs) -> np.ndarray | None:
        """The state x (18) from the newest inputs, or None (and a state fault) if any is missing or stale."""
        limit = self.config.state_timeout_s
        named: dict[str, Input[Any]] = {"base pose": inputs.pose, "arm joints": inputs.arm,
                                        "base odometry": inputs.odom}
        stale = [name for name, fresh in self._fresh(inputs).items() if not fresh]
        pose, arm, odom = inputs.pose.message, inputs.arm.message, inputs.odom.message
        if stale or pose is None or arm is None or odom is None:
            if all(named[name].received == 0 for name in stale):  # start-up: not yet a failure
                self._faults.set("state", f"waiting for the first {', '.join(stale)}", logging.INFO)
            else:
                self._faults.set("state", f"no {', '.join(stale)} within {limit} s")
            return None
        self._faults.set("state", None)
        self._state_seen = True
        return state_vector(pose, arm, odom)

    def _read_window(self, message: TaskWindow | None, now_ns: int | None = None) -> None:
        """Adopt a new task window; one the controller cannot use, or stamped too far from ``now_ns``, is
        rejected and the previous one kept."""
        if message is None:
            return
        content = (message.l_o, message.tasks)
        if content == self._window or content == self._rejected_window:
            return
        if now_ns is not None and abs(message.stamp_ns - now_ns) > self.config.max_window_age_s * 1e9:
            if self._stamp_rejected != (message.stamp_ns, message.seq):  # each message counted once
                self._stamp_rejected = (message.stamp_ns, message.seq)
                self._rejected_inputs += 1
                offset_s = (message.stamp_ns - now_ns) * 1e-9
                self._fallback(f"rejected task window l_o={message.l_o}: stamped {abs(offset_s):.3f} s "
                               f"{'before' if offset_s < 0 else 'after'} the clock (bound "
                               f"{self.config.max_window_age_s} s); keeping the previous window")
                if self._rejected_inputs & (self._rejected_inputs - 1) == 0:  # the 1st, 2nd, 4th, ...
                    self._log.warning("%s (%d inputs rejected so far)", self._last_fallback, self._rejected_inputs)
            return
        try:
            tasks = tasks_from_window(message, self.epoch_ns, self._limits)
        except InputError as error:
            self._rejected_window = content
            self._rejected_inputs += 1
            self._fallback(f"rejected task window l_o={message.l_o} ({error}); keeping the previous window")
            return
        self._window, self._tasks = content, tasks
        self._log.info("task window l_o=%d: %s", message.l_o, [task.id for task in message.tasks])

    def _note_bounds(self, x: np.ndarray) -> None:
        """Log once per excursion when the state leaves (and re-enters) the position bounds it is planned from."""
        q = x[:NQ]
        outside = tuple(np.flatnonzero((q < self._limits.q_lower) | (q > self._limits.q_upper)).tolist())
        if outside and outside != self._outside:
            self._log.warning("state outside the position bounds at joints %s (%s): planning back inside",
                              list(outside), q[list(outside)])
        elif self._outside and not outside:
            self._log.info("state back inside the position bounds")
        self._outside = outside

    def _commanded_velocity(self, t: float, measured: np.ndarray) -> np.ndarray:
        """The current plan's velocity command at ``t`` [s] (model frame), or ``measured`` without a current plan."""
        plan = self._plan
        if plan is None or t - plan.t0 > self.config.plan_timeout_s:
            return measured
        return plan.velocity_command(t, self._limits)

    def _plan_command(self, plan: Plan, t: float, yaw: float) -> VelocityCommand:
        """``plan``'s command at ``t`` [s] for a base at ``yaw`` [rad]."""
        qd, twist = command_fields(plan.velocity_command(t, self._limits), yaw)
        return VelocityCommand(qd, twist, self._plan_source_ns)

    def _fallback(self, reason: str) -> None:
        self._fallbacks += 1
        self._last_fallback = _status_text(reason)

    def _report(self, solve_s: float, window_ids: tuple[str, ...], errors: tuple[float, ...],
                source_stamp_ns: int = 0) -> StatusReport:
        return StatusReport(
            solve_time_ms=min(1e3 * solve_s, MAX_SOLVE_TIME_MS),
            window_ids=window_ids,
            task_errors_m=errors,
            fallback_count=self._fallbacks,
            last_fallback=self._last_fallback,
            deadline_misses=self._control_misses,
            source_stamp_ns=source_stamp_ns,
        )
