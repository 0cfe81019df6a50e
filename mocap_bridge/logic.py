"""The motion-capture bridge's logic: frames in, pose and body messages out; silence and rejects tracked.

No bus, no clock, no threads: the shell (:mod:`mocap_bridge.node`) passes each frame with its transmit stamp
and the time it arrived, publishes what comes back and serialises the calls.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from htmpc_stack.runtime.source_watch import SourceWatch
from mocap_bridge.frame import BodyPose, MocapFrame

SILENT_S = 1.0
"""A backend without a new frame for this long is reported (log, ``degraded`` status) [s]."""


@dataclass(frozen=True)
class FrameFields:
    """The fields of one frame's messages: the base pose (x [m], y [m], yaw [rad]), every other body, and the
    stamps: ``stamp_ns`` the capture, ``transmit_stamp_ns`` when the bridge sent it [ns]."""

    stamp_ns: int
    transmit_stamp_ns: int
    base: tuple[float, float, float]
    bodies: dict[str, BodyPose]


class MocapLogic:
    """Turns frames into messages and watches the backend (see the module docstring)."""

    def __init__(self, backend: str, start_s: float, log: logging.Logger | None = None) -> None:
        self._watch = SourceWatch(f"the {backend} backend", SILENT_S, start_s, log or logging.getLogger(__name__))

    def frame(self, frame: MocapFrame, transmit_stamp_ns: int, now_s: float) -> FrameFields:
        """A frame sent at ``transmit_stamp_ns`` [ns], arriving at ``now_s`` [s]: what to publish."""
        self._watch.arrived(now_s, "sending frames")
        return FrameFields(frame.stamp_ns, transmit_stamp_ns, frame.base, dict(frame.bodies))

    def no_frame(self, now_s: float) -> None:
        """No new frame at ``now_s`` [s]: report the backend once it has been silent for ``SILENT_S``."""
        self._watch.check(now_s, "frame")

    def rejected(self, error: Exception) -> None:
        """A frame's pose failed validation: count it; log the 1st, 2nd, 4th, ... (never a flood)."""
        self._watch.reject("frame", error)

    @property
    def rejected_frames(self) -> int:
        """Frames not published because a pose failed validation."""
        return self._watch.rejected

    def degraded(self) -> bool:
        """Degraded while the backend is silent."""
        return self._watch.silent
