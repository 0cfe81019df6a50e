"""The motion-capture bridge process: the backend's frames on the stack's pose keys.

Each tick publishes the backend's newest frame, if there is one: the base pose on ``state/base/pose``
(BasePose) and every other body on ``mocap/bodies/<name>`` (TrackedBody), stamped with the capture time
(``stamp_ns``) and the time of publication (``transmit_stamp_ns``, the bridge's clock).

Lockstep (``lockstep: true``, ``sim`` backend, simplant in lockstep): the backend publishes as each plant
instant t arrives, on Zenoh's thread, exactly one frame per instant with ``transmit_stamp_ns`` = t (again
for each repeat of t), so a lockstep controller can wait for the pose of each instant; the loop only
watches for silence.
"""

from __future__ import annotations

import math
import sys
import threading
import time

from htmpc_stack.launch import node_main
from htmpc_stack.messages import BasePose, MessageError, TrackedBody
from htmpc_stack.node import Node, Publisher
from mocap_bridge.backend import MOCAP_BACKENDS, MocapBackend
from mocap_bridge.config import MocapConfig
from mocap_bridge.frame import MocapFrame

SILENT_S = 1.0
"""A backend without a new frame for this long is reported (log, ``degraded`` status) [s]."""


class MocapBridge(Node):
    """Publishes motion-capture frames from the configured backend at ``rate_hz``, or per plant instant."""

    config: MocapConfig

    def __init__(self, config: MocapConfig) -> None:
        backend_cls = MOCAP_BACKENDS.load(config.backend)
        super().__init__(config)
        self._pose = self.publisher(self.keys.state_base_pose, BasePose)
        self._bodies: dict[str, Publisher[TrackedBody]] = {}
        self._lock = threading.Lock()  # the fields below: in lockstep, frames arrive on Zenoh's thread
        self._last_frame_s = time.monotonic()
        self._silent = False
        self._rejected_frames = 0
        try:
            self.backend: MocapBackend = backend_cls(self, config)
            if config.lockstep:
                self.backend.start_lockstep(self._publish_checked)
        except BaseException:
            self.close()
            raise

    @property
    def rejected_frames(self) -> int:
        """Frames not published because a pose failed validation (implausible values)."""
        with self._lock:
            return self._rejected_frames

    def step(self) -> None:
        if self.config.lockstep:  # the backend publishes as the plant's instants arrive
            self._watch_silence()
            return
        frame = self.backend.read()
        if frame is None:
            self._watch_silence()
            return
        self._publish_checked(frame, self.now_ns())

    def degraded(self) -> bool:
        """Degraded while the backend is silent."""
        with self._lock:
            return self._silent

    def on_shutdown(self) -> None:
        if hasattr(self, "backend"):
            self.backend.close()

    def _watch_silence(self) -> None:
        """No new frame: report the backend once it has been silent for ``SILENT_S``."""
        with self._lock:
            if self._silent or time.monotonic() - self._last_frame_s <= SILENT_S:
                return
            self._silent = True
        self.log.warning("no frame from the %s backend for %.1f s", self.config.backend, SILENT_S)

    def _publish_checked(self, frame: MocapFrame, transmit_stamp_ns: int) -> None:
        """Publish ``frame``, sent at ``transmit_stamp_ns`` [ns]; an implausible one is counted, not sent."""
        with self._lock:
            self._last_frame_s = time.monotonic()
            resumed, self._silent = self._silent, False
        if resumed:
            self.log.info("the %s backend is sending frames again", self.config.backend)
        try:
            self._publish(frame, transmit_stamp_ns)
        except MessageError as error:
            with self._lock:
                self._rejected_frames += 1
                rejected = self._rejected_frames
            if math.log2(rejected).is_integer():  # 1st, 2nd, 4th, ...: never a flood
                self.log.warning("implausible frame not published (%d so far): %s", rejected, error)

    def _publish(self, frame: MocapFrame, transmit_stamp_ns: int) -> None:
        x, y, yaw = frame.base
        stamps = {"stamp_ns": frame.stamp_ns, "transmit_stamp_ns": transmit_stamp_ns}
        self._pose.publish(**stamps, x=x, y=y, yaw=yaw)
        for name, pose in frame.bodies.items():
            if name not in self._bodies:
                self._bodies[name] = self.publisher(self.keys.mocap_body(name), TrackedBody)
                self.log.info("tracking %s", name)
            self._bodies[name].publish(**stamps, name=name, position=pose.position, quaternion=pose.quaternion)


def main(argv: list[str] | None = None) -> int:
    return node_main("Motion-capture bridge", "mocap", MocapConfig, MocapBridge, argv)


if __name__ == "__main__":
    sys.exit(main())
