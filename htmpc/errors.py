"""Typed project errors.

Every failure the library can diagnose raises one of these, never a bare ``assert`` or a crash in C++.
"""

from __future__ import annotations


class HTMPCError(Exception):
    """Base class of all errors raised by the :mod:`htmpc` library."""


class ConfigError(HTMPCError, ValueError):
    """A configuration is inconsistent (e.g. lower bound above upper bound, negative weight)."""


class InputError(HTMPCError, ValueError):
    """A run-time input is malformed: wrong shape, NaN/Inf, or outside its declared range."""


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
