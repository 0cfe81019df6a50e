"""The driver library's exception type, and its subclass for a device that does not answer."""

from stackbase.errors import DeviceError, StackError


class DriverError(StackError, ValueError):
    """A malformed command (wrong shape, NaN/Inf), invalid limits or an unknown backend.

    A command that raises it is never forwarded: the driver keeps its previous output. An invalid
    driver setting raises :class:`~stackbase.errors.ConfigError` instead.
    """


class UnreachableError(DriverError, DeviceError):
    """The device did not answer: no connection, a timeout or a connection closed by the other side.

    Unlike a refusal (the device answered no), this may pass once the device is up: a backend retries it at
    start-up until its start-up time is over, then raises :class:`~stackbase.errors.DeviceError`. It is one
    itself, so a probe that finds no device exits as a device that could not be reached.
    """
