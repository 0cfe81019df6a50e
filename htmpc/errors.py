"""Typed project errors.

Every failure the library can diagnose raises one of these, never a bare ``assert`` or a crash in C++.
"""

from __future__ import annotations

from stackbase.errors import ConfigError, InputError, StackError

__all__ = ["ConfigError", "HTMPCError", "InputError", "ModelError", "SolverError", "StackError"]


class HTMPCError(StackError):
    """Base class of the errors only the :mod:`htmpc` library raises (model and solver failures).

    Configuration and input errors are the project-wide :class:`ConfigError` and :class:`InputError`.
    """


class ModelError(HTMPCError):
    """The robot description cannot be loaded or has an unsupported structure."""


class SolverError(HTMPCError):
    """A QP or NLP solve failed or returned a non-finite result.

    Attributes:
        status: the solver's own status string.
        level: hierarchy level (1-based) at which the failure happened, if known.
    """

    def __init__(self, message: str, status: str = "", level: int | None = None) -> None:
        super().__init__(message)
        self.status = status
        self.level = level
