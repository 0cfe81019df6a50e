"""Errors of the instruction planner: a broken scene file, an instruction that cannot be planned, a language
model that cannot be asked or does not answer with a valid plan."""

from __future__ import annotations

from mm_description.errors import ConfigError, InputError, StackError


class SceneError(ConfigError):
    """A scene file is missing, malformed or inconsistent; the message names the file, the line and the field."""


class InstructionError(InputError):
    """An instruction (or a plan for it) cannot be planned: empty, not understood, naming what the scene does
    not have, ambiguous, or asking for what the robot cannot reach. The message says why, in one sentence."""


class LanguageModelError(StackError):
    """The language-model backend failed: the server is down or too slow, or its answer is still not a valid
    plan after one retry. Nothing is planned."""
