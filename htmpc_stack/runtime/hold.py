"""The operator's hold: once set, the robot stays stopped until an operator resumes (``htmpc-stack plan resume``).

Logic only. A driver holds when a second source publishes on its command key (the newcomer must never get the
robot) or, with ``after_command_loss: hold``, when its command stream stops while it was being commanded (a link
cut, a controller that died: a restored link must not move the robot by itself); the controller holds when a
second source publishes on one of its inputs (a forged pose or task window). Each counts the operator's
``resume`` PlanCommands it has received and passes the count in; a resume is refused, and the hold kept, while
what it would resume into is not safe (``blocked``: the second source still publishes, no command stream), and
the refusal is said in the hold's words.
"""

from __future__ import annotations

import logging

from htmpc_stack.messages import HOLD_PREFIX

RESUME_HINT = "htmpc-stack plan resume"
"""What the operator runs to resume."""


class OperatorHold:
    """A latch set by :meth:`hold`, cleared only by an accepted resume (:meth:`take_resumes`); not thread-safe."""

    def __init__(self, what: str, log: logging.Logger) -> None:
        self._what = what
        self._log = log
        self._reason: str | None = None
        self._refused: str | None = None  # why the last resume was refused, while the hold lasts
        self._resumes_seen = 0
        self.holds = 0
        """Holds since start."""

    @property
    def reason(self) -> str | None:
        """Why the hold is on, or None when it is off."""
        return self._reason

    @property
    def detail(self) -> str | None:
        """The hold in words for the NodeStatus (it starts with HOLD_PREFIX), or None when it is off."""
        if self._reason is None:
            return None
        text = f"{HOLD_PREFIX} {self._reason}; commands are ignored until an operator resumes ({RESUME_HINT})"
        return text if self._refused is None else f"{text}; the last resume was refused: {self._refused}"

    def hold(self, reason: str) -> bool:
        """Set the hold for ``reason`` (kept if already on); True if it was off."""
        if self._reason is not None:
            return False
        self._reason, self._refused = reason, None
        self.holds += 1
        self._log.error("%s holds the robot: %s; until an operator resumes (%s)", self._what, reason, RESUME_HINT)
        return True

    def take_resumes(self, resumes: int, blocked: str | None) -> bool:
        """The operator's resumes counted so far (``resumes``); a new one clears the hold unless ``blocked`` (the
        words of why resuming is not safe now). True if the hold was cleared."""
        if resumes <= self._resumes_seen:
            return False
        self._resumes_seen = resumes
        if self._reason is None:
            self._log.info("resume: %s is not holding", self._what)
            return False
        if blocked is not None:
            self._refused = blocked
            self._log.error("resume refused: %s; %s keeps holding", blocked, self._what)
            return False
        self._log.warning("resumed by the operator: %s no longer holds (it held: %s)", self._what, self._reason)
        self._reason = self._refused = None
        return True
