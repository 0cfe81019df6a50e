"""The controller node's settings (:class:`HTMPCNodeConfig`), loaded from the profile and checked at start-up."""

from __future__ import annotations

from dataclasses import dataclass, replace

from htmpc.config import HTMPCConfig, QPSettings
from htmpc.controller import HTMPC
from htmpc.node.logic import ControlSettings
from htmpc.paramsets import load_params
from htmpc_stack.keys import check_name
from htmpc_stack.node import NodeConfig
from stackbase.checks import boolean, choice, integer, positive
from stackbase.errors import ConfigError
from stackbase.units import NS_PER_S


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
            prefixes, so the default covers ("ee",), ("base",), ("ee", "base") and ("base", "ee"), and the
            single-task architecture's ("base_pose",) and ("base_pose", "ee").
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
        lockstep: drive the lockstep plant in simulated time (see :mod:`htmpc.node.lockstep_control`).
        max_window_age_s: a new task window stamped more than this before or after the node's clock (wall
            time; simulated time in lockstep) is not followed; the previous window is kept [s].
        lockstep_wait_s: lockstep: wall time to wait for the inputs of an instant before going on with
            the newest ones, with a warning (a peer that died) [s].
        qp_backend: the controller's QP solver: ``clarabel``, ``daqp``, either with ``+condensed`` (the
            states eliminated, the QP in the inputs); ``daqp+condensed`` (default) is the fastest (``htmpc bench``).
        params: the controller's parameter set, a name (``published``, the authors' paper-era snapshot;
            ``july-2023``, their earlier weights) or a TOML file (:func:`htmpc.paramsets.load_params`).
        device_nodes: the hardware drivers whose NodeStatus the node follows in real time: while one reports a
            device fault (``degraded`` with a detail: a protective stop, a silent wheel driver) or is stopping,
            the whole robot is commanded zero and the fault is the step's fallback reason.
    """

    name: str = "htmpc"
    rate_hz: float = 100.0
    control_rate_hz: float = 10.0
    state_timeout_s: float = 0.2
    plan_timeout_s: float = 0.5
    base_speed_limit_m_s: float | None = None
    prepare: tuple[tuple[str, ...], ...] = (("ee", "base"), ("base", "ee"), ("base_pose",), ("base_pose", "ee"))
    state_wait_s: float = 0.006
    realtime_priority: int | None = None
    velocity_state: str = "commanded"
    lockstep: bool = False
    lockstep_wait_s: float = 5.0
    max_window_age_s: float = 0.5
    device_nodes: tuple[str, ...] = ("ur10", "ridgeback")
    qp_backend: str = "daqp+condensed"
    params: str = "published"

    def __post_init__(self) -> None:
        super().__post_init__()
        QPSettings.from_label(self.qp_backend)  # raises ConfigError naming the choices
        positive("control_rate_hz", self.control_rate_hz, unit="Hz")
        for name in ("state_timeout_s", "plan_timeout_s", "state_wait_s", "lockstep_wait_s", "max_window_age_s"):
            positive(name, getattr(self, name), unit="s")
        if self.realtime_priority is not None:
            integer("realtime_priority", self.realtime_priority, lo=1, hi=99)
        choice("velocity_state", self.velocity_state, ("commanded", "measured"))
        boolean("lockstep", self.lockstep)
        for device in self.device_nodes:
            try:
                check_name(device, "device node")
            except ValueError as exc:
                raise ConfigError(f"device_nodes: {exc}") from None
        if self.lockstep:
            ratio = self.rate_hz / self.control_rate_hz
            step_ns = NS_PER_S / self.rate_hz
            if abs(ratio - round(ratio)) > 1e-9 or abs(step_ns - round(step_ns)) > 1e-6:
                raise ConfigError(f"lockstep: rate_hz {self.rate_hz} must be a whole multiple of control_rate_hz "
                                  f"{self.control_rate_hz} and its period a whole number of nanoseconds")
        if self.base_speed_limit_m_s is not None:
            positive("base_speed_limit_m_s", self.base_speed_limit_m_s, unit="m/s")
        if self.control_rate_hz > self.rate_hz:
            raise ConfigError(f"control_rate_hz {self.control_rate_hz} exceeds the loop rate_hz {self.rate_hz}")
        if self.plan_timeout_s <= 1.0 / self.control_rate_hz:
            raise ConfigError(f"plan_timeout_s {self.plan_timeout_s} must exceed the control period "
                              f"{1.0 / self.control_rate_hz} s")
        prepare = tuple(tuple(kinds) for kinds in self.prepare)
        for i, kinds in enumerate(prepare):
            if not kinds:
                raise ConfigError(f"prepare[{i}]: expected a non-empty list of task kinds {sorted(HTMPC.KINDS)}")
            for j, kind in enumerate(kinds):
                choice(f"prepare[{i}][{j}]", kind, sorted(HTMPC.KINDS))
        object.__setattr__(self, "prepare", prepare)
        load_params(self.params)  # a wrong name or file fails at start-up, with the known sets

    def controller_config(self) -> HTMPCConfig:
        """The controller's parameters: the parameter set ``params`` with this node's QP backend and base speed
        bound."""
        config = replace(load_params(self.params).config(), qp=QPSettings.from_label(self.qp_backend))
        if self.base_speed_limit_m_s is None:
            return config
        return replace(config, limits=config.limits.with_base_speed(self.base_speed_limit_m_s))

    def control_settings(self) -> ControlSettings:
        """What the node's logic needs of these settings."""
        return ControlSettings(state_timeout_s=self.state_timeout_s, plan_timeout_s=self.plan_timeout_s,
                               velocity_state=self.velocity_state, max_window_age_s=self.max_window_age_s,
                               instants_per_control_step=self.instants_per_control_step)

    @property
    def instant_ns(self) -> int:
        """Lockstep: simulated time between two instants, one loop period [ns]."""
        return round(NS_PER_S / self.rate_hz)

    @property
    def instants_per_control_step(self) -> int:
        """Lockstep: instants from one control step to the next."""
        return round(self.rate_hz / self.control_rate_hz)
