"""The one exception type of the driver library."""


class DriverError(ValueError):
    """An invalid driver configuration or a malformed command (wrong shape, NaN/Inf).

    A command that raises it is never forwarded: the driver keeps its previous output.
    """
