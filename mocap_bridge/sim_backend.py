"""Motion-capture backend ``sim``: simplant's true poses, with the configured noise and latency."""

from __future__ import annotations

import threading

from htmpc_stack.messages import PlantBaseState, TrackedBody
from htmpc_stack.node import Node
from mocap_bridge.backend import FrameSink, MocapBackend
from mocap_bridge.backend_settings import SimSettings
from mocap_bridge.capture import SimCapture
from mocap_bridge.config import MocapConfig
from mocap_bridge.frame import MocapFrame
from mocap_bridge.pose_noise import PoseNoise


class SimMocapBackend(MocapBackend):
    """Captures a frame whenever the plant's clock advances: its base pose plus the newest body poses.

    Reads ``plant/state/base`` and ``plant/bodies/*`` and hands them to :class:`mocap_bridge.capture.SimCapture`
    (noise, latency in plant time, restarts). Lockstep (:meth:`start_lockstep`): driven by the arrival of each
    base state, on Zenoh's thread, the sink gets the frame of each plant instant with transmit stamp t.
    """

    Settings = SimSettings
    supports_lockstep = True
    device = "simplant's poses"

    def __init__(self, node: Node, config: MocapConfig) -> None:
        self._log = node.log
        s = SimSettings.of(config)
        self._capture = SimCapture(PoseNoise(s.position_noise_std_m, s.orientation_noise_std_rad, s.seed),
                                   s.latency_ns, node.log)
        self._lock = threading.Lock()  # lockstep: the capture, and the order of frames handed to the sink
        self._sink: FrameSink | None = None
        self._bodies = node.subscribe(node.keys.all_plant_bodies, TrackedBody)
        self._base = node.subscribe(node.keys.plant_state_base, PlantBaseState, on_message=self._on_base)

    def read(self) -> MocapFrame | None:
        return self._capture.read(self._base.get(), self._bodies.by_key().values())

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
                self._sink(self._capture.lockstep_frame(base, self._bodies.by_key().values()), base.stamp_ns)
            except Exception:  # whatever fails, Zenoh's thread lives on
                self._log.exception("no frame published for the plant instant %d ns", base.stamp_ns)
