"""The one exception type of the motion-capture bridge."""

from stackbase.errors import StackError


class MocapError(StackError, ValueError):
    """An invalid bridge input or parameter (out-of-order stamps, negative noise, a backend that cannot
    run in lockstep). An invalid bridge setting raises :class:`~stackbase.errors.ConfigError`."""
