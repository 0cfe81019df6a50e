"""The motion-capture bridge's logic: frames in, pose and body messages out; silence and rejects tracked.

No bus, no clock, no threads: the shell (:mod:`mocap_bridge.node`) passes each frame with its transmit stamp
and the time it arrived, publishes what comes back and serialises the calls.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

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
        self._backend = backend
        self._log = log or logging.getLogger(__name__)
        self._last_frame_s = start_s
        self._silent = False
        self._rejected_frames = 0

    def frame(self, frame: MocapFrame, transmit_stamp_ns: int, now_s: float) -> FrameFields:
        """A frame sent at ``transmit_stamp_ns`` [ns], arriving at ``now_s`` [s]: what to publish."""
        self._last_frame_s = now_s
        if self._silent:
            self._silent = False
            self._log.info("the %s backend is sending frames again", self._backend)
        return FrameFields(frame.stamp_ns, transmit_stamp_ns, frame.base, dict(frame.bodies))

    def no_frame(self, now_s: float) -> None:
        """No new frame at ``now_s`` [s]: report the backend once it has been silent for ``SILENT_S``."""
        if self._silent or now_s - self._last_frame_s <= SILENT_S:
            return
        self._silent = True
        self._log.warning("no frame from the %s backend for %.1f s", self._backend, SILENT_S)

    def rejected(self, error: Exception) -> None:
        """A frame's pose failed validation: count it; log the 1st, 2nd, 4th, ... (never a flood)."""
        self._rejected_frames += 1
        if math.log2(self._rejected_frames).is_integer():
            self._log.warning("implausible frame not published (%d so far): %s", self._rejected_frames, error)

    @property
    def rejected_frames(self) -> int:
        """Frames not published because a pose failed validation."""
        return self._rejected_frames

    def degraded(self) -> bool:
        """Degraded while the backend is silent."""
        return self._silent
