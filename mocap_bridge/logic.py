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
    base: tuple[float, float, float] | None
    bodies: dict[str, BodyPose]


class MocapLogic:
    """Turns frames into messages and watches the backend (see the module docstring)."""

    def __init__(self, backend: str, start_s: float, log: logging.Logger | None = None) -> None:
        self._log = log or logging.getLogger(__name__)
        self._watch = SourceWatch(f"the {backend} backend", SILENT_S, start_s, self._log)
        self._lost: tuple[str, ...] = ()
        self.frames_without_base = 0
        """Frames whose base pose was withheld because the capture system did not track the base."""

    def frame(self, frame: MocapFrame, transmit_stamp_ns: int, now_s: float) -> FrameFields:
        """A frame sent at ``transmit_stamp_ns`` [ns], arriving at ``now_s`` [s]: what to publish (no base pose
        while the base is not tracked). Tracking loss and its end are logged when the set of lost bodies changes."""
        self._watch.arrived(now_s, "sending frames")
        lost = tuple(sorted(frame.lost))
        if lost != self._lost:
            if lost:
                self._log.warning("tracking lost: %s%s", ", ".join(lost),
                                  " (the base pose is withheld)" if frame.base is None else "")
            else:
                self._log.warning("tracking back: %s", ", ".join(self._lost))
            self._lost = lost
        if frame.base is None:
            self.frames_without_base += 1
        return FrameFields(frame.stamp_ns, transmit_stamp_ns, frame.base, dict(frame.bodies))

    @property
    def lost(self) -> tuple[str, ...]:
        """The bodies the capture system did not track in the newest frame."""
        return self._lost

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
        """Degraded while the backend is silent or a configured body is not tracked."""
        return self._watch.silent or bool(self._lost)

    def detail(self) -> str | None:
        """Why the bridge is degraded, in words (None: it is not)."""
        parts = []
        if self._watch.silent:
            parts.append(f"no frame for {SILENT_S:g} s")
        if self._lost:
            parts.append(f"not tracked: {', '.join(self._lost)}")
        return "; ".join(parts) or None
