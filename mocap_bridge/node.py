"""The motion-capture bridge process: the backend's frames on the stack's pose keys.

Each tick publishes the backend's newest frame, if there is one: the base pose on ``state/base/pose``
(BasePose) and every other body on ``mocap/bodies/<name>`` (TrackedBody), stamped with the capture time
(``stamp_ns``) and the time of publication (``transmit_stamp_ns``, the bridge's clock).

Lockstep (``lockstep: true``, ``sim`` backend, simplant in lockstep): the backend publishes as each plant
instant t arrives, on Zenoh's thread, exactly one frame per instant with ``transmit_stamp_ns`` = t (again
for each repeat of t), so a lockstep controller can wait for the pose of each instant; the loop only
watches for silence. The logic (frames to messages, silence, rejects) is :class:`mocap_bridge.logic.MocapLogic`.
"""

from __future__ import annotations

import sys
import threading
import time

from htmpc_stack.launch import node_main
from htmpc_stack.messages import BasePose, MessageError, TrackedBody
from htmpc_stack.node import Node, Publisher
from mocap_bridge.backend import MOCAP_BACKENDS, MocapBackend
from mocap_bridge.config import MocapConfig
from mocap_bridge.frame import MocapFrame
from mocap_bridge.logic import SILENT_S, FrameFields, MocapLogic

__all__ = ["SILENT_S", "MocapBridge", "main"]


class MocapBridge(Node):
    """Publishes motion-capture frames from the configured backend at ``rate_hz``, or per plant instant."""

    config: MocapConfig

    def __init__(self, config: MocapConfig) -> None:
        backend_cls = MOCAP_BACKENDS.load(config.backend)
        super().__init__(config)
        self._pose = self.publisher(self.keys.state_base_pose, BasePose)
        self._bodies: dict[str, Publisher[TrackedBody]] = {}
        self._lock = threading.Lock()  # the logic: in lockstep, frames arrive on Zenoh's thread
        self.logic = MocapLogic(config.backend, time.monotonic(), self.log)
        try:
            self.backend: MocapBackend = backend_cls(self, config)
            # Real time: the tick reads the newest frame. Lockstep: the backend hands each instant's frame over.
            self._reads_at_tick = self.runner.select(realtime=lambda: True, lockstep=self._start_lockstep)
        except BaseException:
            self.close()
            raise

    def _start_lockstep(self) -> bool:
        self.backend.start_lockstep(self._publish_checked)
        return False

    @property
    def rejected_frames(self) -> int:
        """Frames not published because a pose failed validation (implausible values)."""
        with self._lock:
            return self.logic.rejected_frames

    def step(self) -> None:
        frame = self.backend.read() if self._reads_at_tick else None
        if frame is None:
            with self._lock:
                self.logic.no_frame(time.monotonic())
            return
        self._publish_checked(frame, self.now_ns())

    def degraded(self) -> bool:
        """Degraded while the backend is silent or a configured body is not tracked."""
        with self._lock:
            return self.logic.degraded()

    def status_detail(self) -> str | None:
        with self._lock:
            return self.logic.detail()

    def on_shutdown(self) -> None:
        if hasattr(self, "backend"):
            self.backend.close()

    def _publish_checked(self, frame: MocapFrame, transmit_stamp_ns: int) -> None:
        """Publish ``frame``, sent at ``transmit_stamp_ns`` [ns]; an implausible one is counted, not sent."""
        with self._lock:
            fields = self.logic.frame(frame, transmit_stamp_ns, time.monotonic())
        try:
            self._publish(fields)
        except MessageError as error:
            with self._lock:
                self.logic.rejected(error)

    def _publish(self, fields: FrameFields) -> None:
        stamps = {"stamp_ns": fields.stamp_ns, "transmit_stamp_ns": fields.transmit_stamp_ns}
        if fields.base is not None:  # withheld while the base is not tracked: the controller sees it stale
            x, y, yaw = fields.base
            self._pose.publish(**stamps, x=x, y=y, yaw=yaw)
        for name, pose in fields.bodies.items():
            if name not in self._bodies:
                self._bodies[name] = self.publisher(self.keys.mocap_body(name), TrackedBody)
                self.log.info("tracking %s", name)
            self._bodies[name].publish(**stamps, name=name, position=pose.position, quaternion=pose.quaternion)


def main(argv: list[str] | None = None) -> int:
    return node_main("Motion-capture bridge", "mocap", MocapConfig, MocapBridge, argv, probe=MOCAP_BACKENDS.probe)


if __name__ == "__main__":
    sys.exit(main())
