"""Health reports: the controller's status after each control step and every node's loop status."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

from htmpc_stack.messages.fields import MAX_WINDOW_TASKS, NAME, SOURCE_STAMP, WORLD_BOUND_M
from htmpc_stack.messages.message import COUNT, STAMP, Message
from htmpc_stack.messages.schema import Array, Float, MessageError, Opt, Str, spec

NodeState = Literal["starting", "running", "degraded", "stopping"]

DETAIL_MAX_CHARS = 500
DETAIL_PATTERN = rf"[^\x00-\x1f]{{0,{DETAIL_MAX_CHARS}}}"
"""NodeStatus.detail: one line of printable text; a node clips longer text (:func:`clip_detail`)."""


HOLD_PREFIX = "holding the robot:"
"""How a NodeStatus detail begins while the node holds the robot until an operator resumes
(:class:`htmpc_stack.runtime.hold.OperatorHold`): the demo and the supervisor name it as the device fault it is."""


def clip_detail(text: str) -> str:
    """``text`` as a valid NodeStatus detail: control characters replaced by spaces, clipped with an ellipsis."""
    line = "".join(" " if ord(ch) < 0x20 else ch for ch in text)
    return line if len(line) <= DETAIL_MAX_CHARS else line[: DETAIL_MAX_CHARS - 1] + "\u2026"


@dataclass(frozen=True, kw_only=True)
class ControllerStatus(Message):
    """Health of the controller after a control step."""

    solve_time_ms: float = spec(Float(0.0, 60_000.0), "wall time of the last solve [ms]")
    window_ids: tuple[str, ...] = spec(Array(NAME, 0, MAX_WINDOW_TASKS), "ids of the window tasks solved for")
    task_errors_m: tuple[float, ...] = spec(
        Array(Float(0.0, 2 * WORLD_BOUND_M), 0, MAX_WINDOW_TASKS), "position error of each window task [m]"
    )
    fallback_count: int = spec(COUNT, "solves replaced by the fallback since start")
    last_fallback: str | None = spec(Opt(Str()), "reason for the last fallback, or null if none yet")
    deadline_misses: int = spec(COUNT, "control ticks that overran their period since start")
    source_stamp_ns: int = spec(STAMP, SOURCE_STAMP, default=0)
    trigger_received_ns: int = spec(STAMP, "stack-clock time the controller received (and decoded) the state sample "
                                           "its control step waited for; 0: none (not waited for, or lockstep)",
                                    default=0)
    step_start_ns: int = spec(STAMP, "stack-clock time the control step took its inputs; 0: not measured (lockstep)",
                              default=0)

    def _check(self) -> None:
        if len(self.task_errors_m) != len(self.window_ids):
            raise MessageError(
                "task_errors_m", f"{len(self.task_errors_m)} errors for {len(self.window_ids)} window tasks"
            )


@dataclass(frozen=True, kw_only=True)
class NodeStatus(Message):
    """Periodic health report of a node's loop."""

    node: str = spec(NAME, "node name, as in its key")
    state: NodeState = spec(Str(choices=get_args(NodeState)), "lifecycle state")
    rate_hz: float = spec(Float(0.0, 1e5), "measured loop rate over the last status period [Hz]")
    deadline_misses: int = spec(COUNT, "loop ticks whose work overran the period since start")
    dropped_messages: int = spec(COUNT, "received payloads rejected by decoding or validation since start")
    detail: str | None = spec(
        Opt(Str(pattern=DETAIL_PATTERN)),
        "why the node is degraded, in words (a hardware fault in the device's own words); null when nothing is wrong",
        default=None,
    )
