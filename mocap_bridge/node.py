"""The motion-capture bridge process: the backend's frames on the stack's pose keys.

Each tick publishes the backend's newest frame, if there is one: the base pose on ``state/base/pose``
(BasePose) and every other body on ``mocap/bodies/<name>`` (TrackedBody), stamped with the capture time.
"""

from __future__ import annotations

import math
import sys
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
    """Publishes motion-capture frames from the configured backend at ``rate_hz``."""

    config: MocapConfig

    def __init__(self, config: MocapConfig) -> None:
        backend_cls = MOCAP_BACKENDS.load(config.backend)
        super().__init__(config)
        self._pose = self.publisher(self.keys.state_base_pose, BasePose)
        self._bodies: dict[str, Publisher[TrackedBody]] = {}
        self._last_frame_s = time.monotonic()
        self._silent = False
        self._rejected_frames = 0
        try:
            self.backend: MocapBackend = backend_cls(self, config)
        except BaseException:
            self.close()
            raise

    @property
    def rejected_frames(self) -> int:
        """Frames not published because a pose failed validation (implausible values)."""
        return self._rejected_frames

    def step(self) -> None:
        now_s = time.monotonic()
        frame = self.backend.read()
        if frame is None:
            if not self._silent and now_s - self._last_frame_s > SILENT_S:
                self._silent = True
                self.log.warning("no frame from the %s backend for %.1f s", self.config.backend, SILENT_S)
            return
        self._last_frame_s = now_s
        if self._silent:
            self._silent = False
            self.log.info("the %s backend is sending frames again", self.config.backend)
        try:
            self._publish(frame)
        except MessageError as error:
            self._rejected_frames += 1
            if math.log2(self._rejected_frames).is_integer():  # 1st, 2nd, 4th, ...: never a flood
                self.log.warning("implausible frame not published (%d so far): %s", self._rejected_frames, error)

    def degraded(self) -> bool:
        """Degraded while the backend is silent."""
        return self._silent

    def on_shutdown(self) -> None:
        if hasattr(self, "backend"):
            self.backend.close()

    def _publish(self, frame: MocapFrame) -> None:
        x, y, yaw = frame.base
        self._pose.publish(stamp_ns=frame.stamp_ns, x=x, y=y, yaw=yaw)
        for name, pose in frame.bodies.items():
            if name not in self._bodies:
                self._bodies[name] = self.publisher(self.keys.mocap_body(name), TrackedBody)
                self.log.info("tracking %s", name)
            self._bodies[name].publish(
                stamp_ns=frame.stamp_ns, name=name, position=pose.position, quaternion=pose.quaternion
            )


def main(argv: list[str] | None = None) -> int:
    return node_main("Motion-capture bridge", "mocap", MocapConfig, MocapBridge, argv)


if __name__ == "__main__":
    sys.exit(main())
