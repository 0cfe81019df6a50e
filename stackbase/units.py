"""Units shared by every package: the bus, the recordings and the nodes stamp time in integer nanoseconds."""

from __future__ import annotations

NS_PER_S = 1_000_000_000
"""Nanoseconds in one second (an ``int``: stamps stay exact integers; ``stamp / NS_PER_S`` is a float)."""
