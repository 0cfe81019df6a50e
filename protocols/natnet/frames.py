"""NatNet frames of data (FRAMEOFDATA): rigid bodies and the frame's stamps, both ways.

See :mod:`protocols.natnet.packets` for the SDK facts they follow.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field

from protocols.natnet.errors import NatNetProtocolError
from protocols.natnet.wire import (
    TRACKED,
    MessageId,
    PayloadReader,
    check_version,
    encode_cstring,
    encode_packet,
    format_version,
    pack,
)

# -- frame of data ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RigidBodyData:
    """One rigid body in a frame, in the capture system's frame: position [m], quaternion (x, y, z, w)."""

    body_id: int
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    mean_error: float = 0.0
    params: int = TRACKED

    @property
    def tracked(self) -> bool:
        return bool(self.params & TRACKED)


@dataclass(frozen=True)
class FrameOfData:
    """FRAMEOFDATA. Stamps: ``timestamp_s`` the server's software clock [s]; the camera mid-exposure, data
    received and transmit stamps in ticks of the server's high-resolution clock (SERVERINFO's frequency);
    (4.1+) ``precision_timestamp_s`` and ``precision_timestamp_fraction``, an external precision clock's
    seconds and fraction (the SDK does not state the fraction's unit; 0 when Motive has no such clock)."""

    frame_number: int
    rigid_bodies: tuple[RigidBodyData, ...] = ()
    timestamp_s: float = 0.0
    camera_mid_exposure_ticks: int = 0
    data_received_ticks: int = 0
    transmit_ticks: int = 0
    timecode: int = 0
    timecode_sub: int = 0
    params: int = 0
    marker_sets: tuple[tuple[str, tuple[tuple[float, float, float], ...]], ...] = ()
    unlabeled_markers: tuple[tuple[float, float, float], ...] = ()
    skeletons: tuple[tuple[int, tuple[RigidBodyData, ...]], ...] = field(default=())
    precision_timestamp_s: int = 0
    precision_timestamp_fraction: int = 0


_RIGID_BODY = "i3f4ffh"
_RIGID_BODY_SIZE = struct.calcsize("<" + _RIGID_BODY)


def _encode_rigid_body(body: RigidBodyData) -> bytes:
    return pack(_RIGID_BODY, body.body_id, *body.position, *body.quaternion, body.mean_error, body.params,
                 item=f"rigid body {body.body_id}")


def _read_rigid_body(reader: PayloadReader) -> RigidBodyData:
    body_id, x, y, z, qx, qy, qz, qw, error, params = reader.unpack(_RIGID_BODY, "rigid body")
    return RigidBodyData(body_id, (x, y, z), (qx, qy, qz, qw), error, params)


def encode_frame(frame: FrameOfData, version: Sequence[int]) -> bytes:
    """FRAMEOFDATA in ``version``'s layout (marker sets, unlabeled markers, rigid bodies and skeletons as given;
    no assets, labeled markers, force plates or devices)."""
    v = check_version(version)
    sizes = v >= (4, 1, 0, 0)

    def dataset(count: int, data: bytes) -> bytes:
        return pack("i", count, item="count") + (pack("i", len(data), item="dataset size") if sizes else b"") + data

    marker_sets = b"".join(encode_cstring(name, "marker set name") + pack("i", len(points), item="marker count")
                           + b"".join(pack("3f", *p, item="marker") for p in points)
                           for name, points in frame.marker_sets)
    unlabeled = b"".join(pack("3f", *p, item="marker") for p in frame.unlabeled_markers)
    bodies = b"".join(_encode_rigid_body(b) for b in frame.rigid_bodies)
    skeletons = b"".join(pack("ii", skeleton_id, len(bones), item="skeleton")
                         + b"".join(_encode_rigid_body(b) for b in bones) for skeleton_id, bones in frame.skeletons)
    parts = [pack("i", frame.frame_number, item="frame number"),
             dataset(len(frame.marker_sets), marker_sets),
             dataset(len(frame.unlabeled_markers), unlabeled),
             dataset(len(frame.rigid_bodies), bodies),
             dataset(len(frame.skeletons), skeletons)]
    if sizes:
        parts.append(dataset(0, b""))  # assets
    parts += [dataset(0, b""), dataset(0, b""), dataset(0, b"")]  # labeled markers, force plates, devices
    parts.append(pack("IIdQQQ", frame.timecode, frame.timecode_sub, frame.timestamp_s,
                       frame.camera_mid_exposure_ticks, frame.data_received_ticks, frame.transmit_ticks,
                       item="frame suffix"))
    if sizes:
        parts.append(pack("II", frame.precision_timestamp_s, frame.precision_timestamp_fraction,
                           item="precision timestamp"))
    parts.append(pack("hi", frame.params, 0, item="frame params"))
    return encode_packet(MessageId.FRAMEOFDATA, b"".join(parts))


class _Datasets:
    """A frame's datasets, read in order: each a count and (from 4.1) its size in bytes, checked at its end."""

    def __init__(self, reader: PayloadReader, sizes: bool) -> None:
        self.reader = reader
        self.sizes = sizes
        self._open: tuple[str, int | None, int] = ("", None, 0)

    def begin(self, item: str, size_each: int) -> int:
        """The dataset's item count (at least ``size_each`` bytes each)."""
        n = self.reader.count(item, size_each)
        size = self.reader.unpack("i", f"{item} size")[0] if self.sizes else None
        self._open = (item, size, self.reader.offset)
        return n

    def end(self) -> None:
        item, size, start = self._open
        held = self.reader.offset - start
        if size is not None and held != size:
            raise NatNetProtocolError(f"{self.reader.what}: the {item} announce {size} bytes, hold {held}")

    def skip_unread(self) -> None:
        """Read past the assets (4.1), the labeled markers, the force plates and the devices."""
        reader = self.reader
        if self.sizes:
            for _ in range(self.begin("assets", 12)):
                reader.unpack("i", "asset id")
                reader._take(_RIGID_BODY_SIZE * reader.count("asset rigid body", _RIGID_BODY_SIZE),
                             "asset rigid bodies")
                reader._take(26 * reader.count("asset marker", 26), "asset markers")
            self.end()
        reader._take(26 * self.begin("labeled markers", 26), "labeled markers")
        self.end()
        for item in ("force plates", "devices"):
            for _ in range(self.begin(item, 8)):
                reader.unpack("i", "id")
                for _ in range(reader.count("channel", 4)):
                    reader._take(4 * reader.count("channel value", 4), "channel values")
            self.end()


def decode_frame(payload: bytes, version: Sequence[int]) -> FrameOfData:
    """FRAMEOFDATA in ``version``'s layout; assets, labeled markers, force plates and devices are read past."""
    v = check_version(version)
    sizes = v >= (4, 1, 0, 0)
    reader = PayloadReader(payload, f"FRAMEOFDATA (NatNet {format_version(v)})")
    datasets = _Datasets(reader, sizes)
    (number,) = reader.unpack("i", "frame number")
    marker_sets = []
    for _ in range(datasets.begin("marker sets", 5)):
        name = reader.cstring("marker set name")
        marker_sets.append((name, tuple(reader.unpack("3f", "marker") for _ in range(reader.count("marker", 12)))))
    datasets.end()
    unlabeled = tuple(reader.unpack("3f", "unlabeled marker") for _ in range(datasets.begin("unlabeled markers", 12)))
    datasets.end()
    bodies = tuple(_read_rigid_body(reader) for _ in range(datasets.begin("rigid bodies", _RIGID_BODY_SIZE)))
    datasets.end()
    skeletons = []
    for _ in range(datasets.begin("skeletons", 8)):
        (skeleton_id,) = reader.unpack("i", "skeleton id")
        skeletons.append((skeleton_id, tuple(_read_rigid_body(reader)
                                             for _ in range(reader.count("skeleton bone", _RIGID_BODY_SIZE)))))
    datasets.end()
    datasets.skip_unread()
    timecode, timecode_sub, timestamp, mid, received, transmit = reader.unpack("IIdQQQ", "frame suffix")
    precision = reader.unpack("II", "precision timestamp") if sizes else (0, 0)
    (params,) = reader.unpack("h", "frame params")
    if reader.remaining() >= 4:
        reader.unpack("i", "end-of-data tag")
    return FrameOfData(number, bodies, timestamp, mid, received, transmit, timecode, timecode_sub, params,
                       tuple(marker_sets), unlabeled, tuple(skeletons), precision[0], precision[1])
