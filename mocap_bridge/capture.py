"""The simulated camera's logic: which frame the bridge gets for each plant state (noise, latency, restarts).

No bus, no clock, no threads: each call gets the plant's base state and the newest body poses; time is the
plant's, read from the stamps. :class:`mocap_bridge.sim_backend.SimMocapBackend` feeds it from the plant keys.

Real time (:meth:`SimCapture.read`): each new plant instant is captured (noise drawn), then waits in a delay
line until the plant's clock has passed its stamp plus the latency; the newest frame due is returned.
Lockstep (:meth:`SimCapture.lockstep_frame`): exactly one frame per plant instant t, the newest capture due
at t (stamp + latency <= t); before the first is due (the first latency of simulated time), the first
capture: the robot was at rest before the simulation started, so it is what a delayed camera reports. A
repeat of instant t gets the same frame again, without drawing noise, so that late joiners see it; noise
depends only on the seed and the plant instants. A plant clock that goes back (a restart) starts over.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable

from htmpc_stack.messages import PlantBaseState, TrackedBody
from mocap_bridge.delay_line import DelayLine
from mocap_bridge.frame import BodyPose, MocapFrame
from mocap_bridge.pose_noise import PoseNoise


class SimCapture:
    """Frames of the simulated plant with ``noise`` and ``latency_ns`` [ns] of plant time (see the module)."""

    def __init__(self, noise: PoseNoise, latency_ns: int, log: logging.Logger | None = None) -> None:
        self._noise = noise
        self._delay: DelayLine[MocapFrame] = DelayLine(latency_ns)
        self._log = log or logging.getLogger(__name__)
        self._last: PlantBaseState | None = None  # real time: the newest base state captured
        self._instant: tuple[int, MocapFrame] | None = None  # lockstep: the newest plant instant, its frame
        self._reported: MocapFrame | None = None  # lockstep: the newest frame due; before any, the first capture

    def read(self, base: PlantBaseState | None, bodies: Iterable[TrackedBody]) -> MocapFrame | None:
        """Real time: the newest frame due after the plant state ``base``, or None (nothing new, or none due)."""
        if base is None or base is self._last:
            return None
        if self._last is not None and base.stamp_ns <= self._last.stamp_ns:
            if base.stamp_ns == self._last.stamp_ns:
                return None  # the same instant again (a lockstep plant waiting for its next step)
            self._restart()
        self._last = base
        self._delay.push(base.stamp_ns, self._capture(base, bodies))
        return self._delay.pop(base.stamp_ns)

    def lockstep_frame(self, base: PlantBaseState, bodies: Iterable[TrackedBody]) -> MocapFrame:
        """Lockstep: the frame of the plant instant ``base.stamp_ns``."""
        if self._instant is not None:
            stamp_ns, frame = self._instant
            if base.stamp_ns == stamp_ns:
                return frame
            if base.stamp_ns < stamp_ns:
                self._restart()
        capture = self._capture(base, bodies)
        if self._reported is None:
            self._reported = capture  # the robot was at rest before the first capture: what a delayed camera shows
        self._delay.push(base.stamp_ns, capture)
        due = self._delay.pop_newest(base.stamp_ns)
        if due is not None:
            self._reported = due
        self._instant = (base.stamp_ns, self._reported)
        return self._reported

    def _capture(self, base: PlantBaseState, bodies: Iterable[TrackedBody]) -> MocapFrame:
        """The noisy frame of the plant at ``base``'s instant: its base pose and the given body poses."""
        poses = {body.name: BodyPose(position=body.position, quaternion=body.quaternion) for body in bodies}
        truth = MocapFrame(stamp_ns=base.stamp_ns, base=(base.x, base.y, base.yaw), bodies=poses)
        return self._noise.apply(truth)

    def _restart(self) -> None:
        """The plant's clock went back (a restart): forget the frames of the old run."""
        self._log.info("the plant clock went back (restart): dropping %d delayed frames", len(self._delay))
        self._delay = DelayLine(self._delay.latency_ns)
        self._reported = None
