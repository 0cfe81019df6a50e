"""Motion-capture backend ``sim``: simplant's true poses, with the configured noise and latency."""

from __future__ import annotations

from htmpc_stack.messages import PlantBaseState, TrackedBody
from htmpc_stack.node import Node
from mocap_bridge.backend import MocapBackend
from mocap_bridge.config import MocapConfig
from mocap_bridge.delay_line import DelayLine
from mocap_bridge.frame import BodyPose, MocapFrame
from mocap_bridge.pose_noise import PoseNoise


class SimMocapBackend(MocapBackend):
    """Captures a frame whenever the plant's clock advances: its base pose plus the newest body poses.

    Reads ``plant/state/base`` and ``plant/bodies/*``. Each capture gets noise, then waits in a delay line
    until the plant's clock (the stamps of its base state) has passed its stamp plus the latency, so the
    latency is in plant time and resolved to the plant's and the bridge's periods.
    """

    def __init__(self, node: Node, config: MocapConfig) -> None:
        self._base = node.subscribe(node.keys.plant_state_base, PlantBaseState)
        self._bodies = node.subscribe(node.keys.all_plant_bodies, TrackedBody)
        self._noise = PoseNoise(config.position_noise_std_m, config.orientation_noise_std_rad, config.seed)
        self._delay: DelayLine[MocapFrame] = DelayLine(config.latency_ns)
        self._last: PlantBaseState | None = None
        self._log = node.log

    def read(self) -> MocapFrame | None:
        base = self._base.get()
        if base is None or base is self._last:
            return None
        if self._last is not None and base.stamp_ns <= self._last.stamp_ns:
            if base.stamp_ns == self._last.stamp_ns:
                return None  # the same instant again (a lockstep plant waiting for its next step)
            self._log.info("the plant clock went back (restart): dropping %d delayed frames", len(self._delay))
            self._delay = DelayLine(self._delay.latency_ns)
        self._last = base
        bodies = {
            body.name: BodyPose(position=body.position, quaternion=body.quaternion)
            for body in self._bodies.by_key().values()
        }
        truth = MocapFrame(stamp_ns=base.stamp_ns, base=(base.x, base.y, base.yaw), bodies=bodies)
        self._delay.push(base.stamp_ns, self._noise.apply(truth))
        return self._delay.pop(base.stamp_ns)
