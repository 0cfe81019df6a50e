"""The limits the Ridgeback driver enforces: the base-frame twist limits from the robot description."""

from mm_description.limits import BASE_TWIST_LIMITS

RIDGEBACK_LIMITS = BASE_TWIST_LIMITS
"""Base twist (vx, vy, wz) bounds [m/s, m/s, rad/s] and their rates [m/s^2, m/s^2, rad/s^2]."""
