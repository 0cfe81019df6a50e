"""Errors of the instruction planner: a broken scene file, an instruction that cannot be planned, a language
model that cannot be asked or does not answer with a valid plan."""

from __future__ import annotations

from stackbase.errors import ConfigError, InputError, StackError


class SceneError(ConfigError):
    """A scene file is missing, malformed or inconsistent; the message names the file, the line and the field."""


REFUSAL_REASONS = ("empty", "not_understood", "negation", "conflict", "unknown_name", "unknown_action",
                   "ambiguous", "out_of_reach", "incomplete", "disagreement", "invalid")
"""The kinds of reason an instruction is refused for (:attr:`InstructionError.reason`): nothing said; words
not understood; a negation (never guessed); orders that contradict each other; a name the scene does not
have; an action that is unknown, or does not apply to the name; a reference that fits several entities; a
height out of the arm's reach; something missing (where, until when); two backends' plans that differ; a
plan that breaks the schema."""


class InstructionError(InputError):
    """An instruction (or a plan for it) cannot be planned: empty, not understood, naming what the scene does
    not have, ambiguous, or asking for what the robot cannot reach. The message says why, in one sentence;
    :attr:`reason` is its kind, one of :data:`REFUSAL_REASONS`."""

    def __init__(self, message: str, reason: str = "invalid") -> None:
        super().__init__(message)
        if reason not in REFUSAL_REASONS:
            raise ValueError(f"refusal reason {reason!r}: expected one of {', '.join(REFUSAL_REASONS)}")
        self.reason = reason


class LanguageModelError(StackError):
    """The language-model backend failed: the server is down or too slow, or its answer is still not a valid
    plan after one retry. Nothing is planned."""
