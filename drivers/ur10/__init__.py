"""UR10 arm driver: joint velocity commands in (``cmd/arm/joint_velocity``), joint state out (``state/arm/joints``).

Run: ``python -m drivers.ur10 --profile sim``. Backends: ``sim`` (simplant); RTDE next.
"""
