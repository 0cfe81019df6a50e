"""Lockstep: which simulated instant a set of state messages belongs to (one rule for every follower).

In lockstep the arm joint state and the odometry are stamped with the plant instant they were read at,
and the base pose is transmitted at it (its ``stamp_ns`` is the capture time, up to the motion-capture
latency earlier). A node that follows simulated time serves an instant once all three belong to it.
"""

from __future__ import annotations

from htmpc_stack.messages import ArmJointState, BaseOdometry, BasePose


def state_instant(arm: ArmJointState | None, odom: BaseOdometry | None, pose: BasePose | None) -> int | None:
    """The instant [ns] all three state messages belong to, or None (one missing, or they differ)."""
    if arm is None or odom is None or pose is None:
        return None
    if odom.stamp_ns != arm.stamp_ns or pose.transmit_stamp_ns != arm.stamp_ns:
        return None
    return arm.stamp_ns
