"""The controller node's settings (:class:`HTMPCNodeConfig`), loaded from the profile and checked at start-up."""

from __future__ import annotations

from dataclasses import dataclass, replace

from htmpc.config import QP_BACKENDS, HTMPCConfig, QPSettings
from htmpc.controller import HTMPC
from htmpc.node.logic import ControlSettings
from htmpc.paramsets import load_params
from htmpc_stack.node import NAME, NodeConfig
from stackbase.checks import Boolean, Choice, Integer, Items, Number, OrNone, Text
from stackbase.errors import ConfigError, SettingError
from stackbase.settings import setting
from stackbase.units import NS_PER_S

_POSITIVE_S = Number(lo=0.0, lo_open=True, unit="s")
_POSITIVE_HZ = Number(lo=0.0, lo_open=True, unit="Hz")


@dataclass(frozen=True, kw_only=True)
class HTMPCNodeConfig(NodeConfig):
    """The controller node's ``settings``; every field has a default, so ``settings: {}`` works."""

    name: str = "htmpc"
    rate_hz: float = 100.0  # [Hz] the command loop (paper: 100)
    control_rate_hz: float = setting(_POSITIVE_HZ, 10.0, "HTMPC steps per second (paper: 10)")
    state_timeout_s: float = setting(_POSITIVE_S, 0.2, "a state input older than this stops the robot")
    plan_timeout_s: float = setting(_POSITIVE_S, 0.5,
                                    "a plan older than this is no longer followed (a solve that does not return)")
    base_speed_limit_m_s: float | None = setting(
        OrNone(Number(lo=0.0, lo_open=True, unit="m/s")), None,
        "planar base speed bound of the controller; null keeps the robot's (1.1); the delivery demo uses 0.5")
    prepare: tuple[tuple[str, ...], ...] = setting(
        Items(Items(Choice(tuple(sorted(HTMPC.KINDS))), min_len=1)),
        (("ee", "base"), ("base", "ee"), ("base_pose",), ("base_pose", "ee")),
        "task-kind windows compiled and solved once before the node announces itself (so the first control step on "
        "such a window does no set-up); each covers its prefixes")
    state_wait_s: float = setting(_POSITIVE_S, 0.006,
                                  "longest a control tick waits for a fresh arm joint state (at most half a control "
                                  "period); a later one (a stalled stream) is not waited for")
    realtime_priority: int | None = setting(
        OrNone(Integer(lo=1, hi=99)), None,
        "SCHED_FIFO priority of the control thread; needs the privilege (root or CAP_SYS_NICE, or an rtprio "
        "limit), else a warning and normal scheduling; null: normal scheduling")
    velocity_state: str = setting(
        Choice(("commanded", "measured")), "commanded",
        "the velocities each plan starts from: commanded (the current plan's command at that instant, so a new plan "
        "continues the command without a jump) or measured (the arm's and odometry's); positions are always measured")
    lockstep: bool = setting(Boolean(), False, "drive the lockstep plant in simulated time")
    lockstep_wait_s: float = setting(_POSITIVE_S, 5.0,
                                     "lockstep: wall time to wait for the inputs of an instant before going on with "
                                     "the newest ones, with a warning (a peer that died)")
    max_window_age_s: float = setting(_POSITIVE_S, 0.5,
                                      "a new task window stamped more than this before or after the node's clock "
                                      "(simulated time in lockstep) is not followed; the previous one is kept")
    device_nodes: tuple[str, ...] = setting(
        Items(NAME), ("ur10", "ridgeback"),
        "the hardware drivers whose NodeStatus the node follows: while one reports a device fault or is stopping, "
        "the whole robot is commanded zero")
    qp_backend: str = setting(Choice(tuple(f"{b}{c}" for b in QP_BACKENDS for c in ("", "+condensed"))),
                              "daqp+condensed",
                              "the QP solver; +condensed: the states eliminated (the fastest: htmpc bench)")
    params: str = setting(Text(), "published",
                          "the controller's parameter set: a name (published, the authors' paper-era snapshot; "
                          "july-2023, their earlier weights) or a TOML file")

    def _check(self) -> None:
        if self.lockstep:
            ratio = self.rate_hz / self.control_rate_hz
            step_ns = NS_PER_S / self.rate_hz
            if abs(ratio - round(ratio)) > 1e-9 or abs(step_ns - round(step_ns)) > 1e-6:
                raise SettingError("lockstep", f"{self.lockstep}: rate_hz {self.rate_hz} must be a whole multiple "
                                   f"of control_rate_hz {self.control_rate_hz} and its period a whole number of "
                                   "nanoseconds")
        if self.control_rate_hz > self.rate_hz:
            raise SettingError("control_rate_hz", f"{self.control_rate_hz} exceeds the loop rate_hz {self.rate_hz}")
        if self.plan_timeout_s <= 1.0 / self.control_rate_hz:
            raise SettingError("plan_timeout_s", f"{self.plan_timeout_s} must exceed the control period "
                               f"{1.0 / self.control_rate_hz} s")
        try:
            load_params(self.params)  # a wrong name or file fails at start-up, with the known sets
        except ConfigError as exc:
            raise SettingError("params", f"{self.params!r}: {exc}") from None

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
