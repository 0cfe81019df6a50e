"""The one exception type of the driver library."""

from mm_description.errors import StackError


class DriverError(StackError, ValueError):
    """A malformed command (wrong shape, NaN/Inf), invalid limits or an unknown backend.

    A command that raises it is never forwarded: the driver keeps its previous output. An invalid
    driver setting raises :class:`~mm_description.errors.ConfigError` instead.
    """
