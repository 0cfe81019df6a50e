"""The one exception type the simulated plant raises."""

from mm_description.errors import StackError


class PlantError(StackError, ValueError):
    """A request to the simulated plant was invalid or the physics failed.

    Raised for malformed commands (wrong shape, NaN/Inf), invalid configuration, unknown body names,
    a missing robot description, a diverged simulation or a viewer without a display. A rejected
    request never reaches MuJoCo and leaves the plant state untouched.
    """
