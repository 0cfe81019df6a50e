"""What a motion-capture emulator serves: capture frames of named rigid bodies, from a :class:`BodySource`.

Poses are in the stack's world frame (z up, metres; quaternions (x, y, z, w), unit norm). Each protocol server
converts them once into its capture system's convention (e.g. OptiTrack's y-up) when it encodes a frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class RigidBodySample:
    """One rigid body in one capture frame: ``name``, a numeric ``body_id`` (NatNet's streaming id; VRPN reports
    each body as sensor 0 of the tracker named after it), world-frame ``position`` [m] and ``quaternion`` (x, y,
    z, w); ``tracked`` False while the system has lost it (the protocols send it flagged, or not at all)."""

    name: str
    body_id: int
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    tracked: bool = True


@dataclass(frozen=True)
class CaptureFrame:
    """Everything the system captured at ``stamp_ns`` [ns, stack clock]: frame ``number`` (counts up from 0)."""

    number: int
    stamp_ns: int
    bodies: tuple[RigidBodySample, ...]


class BodySource(Protocol):
    """Where an emulator's poses come from (simplant over the bus, a trajectory file, a fixed scene)."""

    def bodies(self) -> Sequence[tuple[str, int]]:
        """The rigid bodies it serves, as (name, body_id), for the protocols' model definitions."""
        ...

    def capture(self, now_ns: int) -> CaptureFrame | None:
        """The frame captured at ``now_ns`` [ns, stack clock], or None if there is nothing to capture yet."""
        ...


class StaticBodySource:
    """A fixed scene (tests): the same poses in every frame, numbered from 0."""

    def __init__(self, samples: Sequence[RigidBodySample]) -> None:
        self._samples = tuple(samples)
        self._number = 0

    def bodies(self) -> Sequence[tuple[str, int]]:
        return [(s.name, s.body_id) for s in self._samples]

    def capture(self, now_ns: int) -> CaptureFrame | None:
        frame = CaptureFrame(self._number, now_ns, self._samples)
        self._number += 1
        return frame
