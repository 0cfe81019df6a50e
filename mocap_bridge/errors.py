"""The one exception type of the motion-capture bridge."""


class MocapError(ValueError):
    """An invalid bridge configuration or input (negative latency, noise, out-of-order stamps)."""
