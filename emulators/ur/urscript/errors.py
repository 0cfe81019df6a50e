"""The errors of the emulator's URScript: a script it cannot compile, and a program that fails while it runs."""

from __future__ import annotations

from emulators.ur.errors import EmulatorError


class URScriptError(EmulatorError):
    """A URScript program the emulated controller does not run, or no longer runs; the message says why."""


class CompileError(URScriptError):
    """The script does not parse, or uses something outside the emulator's URScript subset (the controller would
    not start it)."""


class ScriptRuntimeError(URScriptError):
    """The running program failed (an undefined name, a type error, a runaway thread): the controller stops it."""


class ScriptValueError(URScriptError):
    """A bad value in an operation or a builtin's arguments; the interpreter reports it as a
    :class:`ScriptRuntimeError` with the statement's line."""
