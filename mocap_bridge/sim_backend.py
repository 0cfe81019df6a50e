"""Motion-capture backend ``sim``: simplant's true poses, with the configured noise and latency."""

from __future__ import annotations

import threading

from htmpc_stack.messages import PlantBaseState, TrackedBody
from htmpc_stack.node import Node
from mocap_bridge.backend import FrameSink, MocapBackend
from mocap_bridge.config import MocapConfig
from mocap_bridge.delay_line import DelayLine
from mocap_bridge.frame import BodyPose, MocapFrame
from mocap_bridge.pose_noise import PoseNoise


class SimMocapBackend(MocapBackend):
    """Captures a frame whenever the plant's clock advances: its base pose plus the newest body poses.

    Reads ``plant/state/base`` and ``plant/bodies/*``. Each capture gets noise, then waits in a delay line
    until the plant's clock (the stamps of its base state) has passed its stamp plus the latency, so the
    latency is in plant time and resolved to the plant's and the bridge's periods.

    Lockstep (:meth:`start_lockstep`): driven by the arrival of each base state, on Zenoh's thread. A new
    plant instant t is captured into the delay line, and the sink gets, with transmit stamp t, the newest
    capture due at t (stamp + latency <= t); before the first is due (the first latency of simulated time),
    the first capture: the robot was at rest before the simulation started, so it is what a delayed camera
    reports. A repeat of instant t (the plant waits for its next step) gets the same frame again, without
    drawing noise, so that late joiners see it; noise depends only on the seed and the plant instants.
    """

    def __init__(self, node: Node, config: MocapConfig) -> None:
        self._log = node.log
        self._noise = PoseNoise(config.position_noise_std_m, config.orientation_noise_std_rad, config.seed)
        self._delay: DelayLine[MocapFrame] = DelayLine(config.latency_ns)
        self._last: PlantBaseState | None = None  # real time: the newest base state captured
        self._lock = threading.Lock()  # lockstep: the state below, and the order of frames handed to the sink
        self._sink: FrameSink | None = None
        self._instant: tuple[int, MocapFrame] | None = None  # lockstep: the newest plant instant, its frame
        self._reported: MocapFrame | None = None  # lockstep: the newest frame due; before any, the first capture
        self._bodies = node.subscribe(node.keys.all_plant_bodies, TrackedBody)
        self._base = node.subscribe(node.keys.plant_state_base, PlantBaseState, on_message=self._on_base)

    def read(self) -> MocapFrame | None:
        base = self._base.get()
        if base is None or base is self._last:
            return None
        if self._last is not None and base.stamp_ns <= self._last.stamp_ns:
            if base.stamp_ns == self._last.stamp_ns:
                return None  # the same instant again (a lockstep plant waiting for its next step)
            self._restart()
        self._last = base
        self._delay.push(base.stamp_ns, self._capture(base))
        return self._delay.pop(base.stamp_ns)

    def start_lockstep(self, sink: FrameSink) -> None:
        with self._lock:
            self._sink = sink

    def close(self) -> None:
        with self._lock:
            self._sink = None  # once this returns, no frame reaches the sink: the bridge's session may close

    def _on_base(self, base: PlantBaseState) -> None:
        """Zenoh's thread: in lockstep, hand the sink the frame of ``base``'s instant. Never raises."""
        with self._lock:
            if self._sink is None:
                return
            try:
                self._sink(self._lockstep_frame(base), base.stamp_ns)
            except Exception:  # whatever fails, Zenoh's thread lives on
                self._log.exception("no frame published for the plant instant %d ns", base.stamp_ns)

    def _lockstep_frame(self, base: PlantBaseState) -> MocapFrame:
        """The frame of the plant instant ``base.stamp_ns`` (see the class docstring); call under the lock."""
        if self._instant is not None:
            stamp_ns, frame = self._instant
            if base.stamp_ns == stamp_ns:
                return frame
            if base.stamp_ns < stamp_ns:
                self._restart()
        capture = self._capture(base)
        if self._reported is None:
            self._reported = capture  # the robot was at rest before the first capture: what a delayed camera shows
        self._delay.push(base.stamp_ns, capture)
        due = self._delay.pop_newest(base.stamp_ns)
        if due is not None:
            self._reported = due
        self._instant = (base.stamp_ns, self._reported)
        return self._reported

    def _capture(self, base: PlantBaseState) -> MocapFrame:
        """The noisy frame of the plant at ``base``'s instant: its base pose and the newest body poses."""
        bodies = {
            body.name: BodyPose(position=body.position, quaternion=body.quaternion)
            for body in self._bodies.by_key().values()
        }
        truth = MocapFrame(stamp_ns=base.stamp_ns, base=(base.x, base.y, base.yaw), bodies=bodies)
        return self._noise.apply(truth)

    def _restart(self) -> None:
        """The plant's clock went back (a restart): forget the frames of the old run."""
        self._log.info("the plant clock went back (restart): dropping %d delayed frames", len(self._delay))
        self._delay = DelayLine(self._delay.latency_ns)
        self._reported = None
