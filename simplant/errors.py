"""The exception type the simulated plant raises, and its subclass for an invalid plant configuration."""

from stackbase.errors import ConfigError, StackError


class PlantError(StackError, ValueError):
    """A request to the simulated plant was invalid or the physics failed.

    Raised for malformed commands (wrong shape, NaN/Inf), invalid configuration, unknown body names,
    a missing robot description, a diverged simulation or a viewer without a display. A rejected
    request never reaches MuJoCo and leaves the plant state untouched.
    """


class PlantConfigError(PlantError, ConfigError):
    """An invalid plant configuration: a process that cannot start for it exits as a configuration error."""
