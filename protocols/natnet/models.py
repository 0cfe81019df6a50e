"""NatNet model definitions (MODELDEF): rigid bodies, cameras, force plates and devices, both ways.

See :mod:`protocols.natnet.packets` for the SDK facts they follow.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from protocols.natnet.errors import NatNetProtocolError
from protocols.natnet.wire import (
    DatasetType,
    MessageId,
    PayloadReader,
    Version,
    check_version,
    encode_cstring,
    encode_packet,
    format_version,
    pack,
)

# -- model definitions --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MarkerDescription:
    position: tuple[float, float, float]
    active_label: int = 0
    name: str = ""


@dataclass(frozen=True)
class RigidBodyDescription:
    name: str
    body_id: int
    parent_id: int = -1
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    markers: tuple[MarkerDescription, ...] = ()


@dataclass(frozen=True)
class CameraDescription:
    """A camera: its name, position [m] and orientation (x, y, z, w) in the capture system's frame."""

    name: str
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class ForcePlateDescription:
    """A force plate: ``calibration`` the 12 x 12 matrix row by row, ``corners`` 4 x 3 values [m]."""

    plate_id: int
    serial: str
    width: float = 0.0
    length: float = 0.0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    calibration: tuple[float, ...] = (0.0,) * 144
    corners: tuple[float, ...] = (0.0,) * 12
    plate_type: int = 0
    channel_data_type: int = 0
    channel_names: tuple[str, ...] = ()


@dataclass(frozen=True)
class DeviceDescription:
    """A peripheral device (e.g. an analog input board) and its channels."""

    device_id: int
    name: str
    serial: str = ""
    device_type: int = 0
    channel_data_type: int = 0
    channel_names: tuple[str, ...] = ()


Description = RigidBodyDescription | CameraDescription | ForcePlateDescription | DeviceDescription


@dataclass(frozen=True)
class ModelDefinitions:
    """MODELDEF: the rigid bodies, marker sets, cameras, force plates and devices; skeletons are read past (their
    bones are rigid bodies), and other datasets (assets) are skipped by size and counted in ``skipped`` by type."""

    rigid_bodies: tuple[RigidBodyDescription, ...]
    marker_sets: tuple[tuple[str, tuple[str, ...]], ...] = ()
    skipped: tuple[int, ...] = ()
    cameras: tuple[CameraDescription, ...] = ()
    force_plates: tuple[ForcePlateDescription, ...] = ()
    devices: tuple[DeviceDescription, ...] = ()


def _encode_rigid_body_description(body: RigidBodyDescription, version: Version) -> bytes:
    item = f"rigid body description {body.name!r}"
    out = [encode_cstring(body.name, "rigid body name"),
           pack("ii3f", body.body_id, body.parent_id, *body.offset, item=item),
           pack("i", len(body.markers), item=item)]
    out += [pack("3f", *m.position, item=item) for m in body.markers]
    out += [pack("i", m.active_label, item=item) for m in body.markers]
    if version[0] >= 4:
        out += [encode_cstring(m.name, "marker name") for m in body.markers]
    return b"".join(out)


def _read_rigid_body_description(reader: PayloadReader, version: Version) -> RigidBodyDescription:
    name = reader.cstring("rigid body name")
    body_id, parent_id, *offset = reader.unpack("ii3f", "rigid body description")
    n = reader.count("rigid body marker", 16)
    positions = [reader.unpack("3f", "marker position") for _ in range(n)]
    labels = [reader.unpack("i", "marker active label")[0] for _ in range(n)]
    names = [reader.cstring("marker name") for _ in range(n)] if version[0] >= 4 else [""] * n
    markers = tuple(MarkerDescription((p[0], p[1], p[2]), label, marker_name)
                    for p, label, marker_name in zip(positions, labels, names, strict=True))
    return RigidBodyDescription(name, body_id, parent_id, (offset[0], offset[1], offset[2]), markers)


def _names(names: Sequence[str], item: str) -> bytes:
    return pack("i", len(names), item=item) + b"".join(encode_cstring(n, item) for n in names)


def _read_names(reader: PayloadReader, item: str) -> tuple[str, ...]:
    return tuple(reader.cstring(item) for _ in range(reader.count(item, 1)))


def _encode_description(description: Description, version: Version) -> tuple[int, bytes]:
    """(dataset type, bytes) of one description."""
    if isinstance(description, RigidBodyDescription):
        return DatasetType.RIGID_BODY, _encode_rigid_body_description(description, version)
    if isinstance(description, CameraDescription):
        item = f"camera description {description.name!r}"
        return DatasetType.CAMERA, (encode_cstring(description.name, "camera name")
                                    + pack("3f4f", *description.position, *description.orientation, item=item))
    if isinstance(description, ForcePlateDescription):
        item = f"force plate description {description.plate_id}"
        if len(description.calibration) != 144 or len(description.corners) != 12:
            raise NatNetProtocolError(f"{item}: the calibration needs 144 values and the corners 12")
        return DatasetType.FORCE_PLATE, (
            pack("i", description.plate_id, item=item) + encode_cstring(description.serial, "force plate serial")
            + pack("2f3f144f12fii", description.width, description.length, *description.origin,
                    *description.calibration, *description.corners, description.plate_type,
                    description.channel_data_type, item=item)
            + _names(description.channel_names, "force plate channel name"))
    item = f"device description {description.device_id}"
    return DatasetType.DEVICE, (
        pack("i", description.device_id, item=item) + encode_cstring(description.name, "device name")
        + encode_cstring(description.serial, "device serial")
        + pack("ii", description.device_type, description.channel_data_type, item=item)
        + _names(description.channel_names, "device channel name"))


def _read_force_plate_description(reader: PayloadReader) -> ForcePlateDescription:
    (plate_id,) = reader.unpack("i", "force plate id")
    serial = reader.cstring("force plate serial")
    values = reader.unpack("2f3f144f12fii", "force plate description")
    return ForcePlateDescription(plate_id, serial, values[0], values[1], (values[2], values[3], values[4]),
                                 tuple(values[5:149]), tuple(values[149:161]), values[161], values[162],
                                 _read_names(reader, "force plate channel name"))


def _read_device_description(reader: PayloadReader) -> DeviceDescription:
    (device_id,) = reader.unpack("i", "device id")
    name = reader.cstring("device name")
    serial = reader.cstring("device serial")
    device_type, channel_data_type = reader.unpack("ii", "device description")
    return DeviceDescription(device_id, name, serial, device_type, channel_data_type,
                             _read_names(reader, "device channel name"))


def _read_camera_description(reader: PayloadReader) -> CameraDescription:
    name = reader.cstring("camera name")
    x, y, z, qx, qy, qz, qw = reader.unpack("3f4f", "camera description")
    return CameraDescription(name, (x, y, z), (qx, qy, qz, qw))


def encode_model_definitions(descriptions: Sequence[Description], version: Sequence[int]) -> bytes:
    """MODELDEF with one dataset per description (rigid bodies, cameras, force plates, devices), in order, in
    ``version``'s layout."""
    v = check_version(version)
    out = [pack("i", len(descriptions), item="dataset count")]
    for description in descriptions:
        kind, data = _encode_description(description, v)
        out.append(pack("i", kind, item="dataset type"))
        if v >= (4, 1, 0, 0):
            out.append(pack("i", len(data), item="dataset size"))
        out.append(data)
    return encode_packet(MessageId.MODELDEF, b"".join(out))


def decode_model_definitions(payload: bytes, version: Sequence[int]) -> ModelDefinitions:
    """MODELDEF in ``version``'s layout: rigid bodies, marker sets, skeletons (their bones are rigid bodies),
    cameras, force plates and devices in every version; other dataset types are skipped by their size in 4.1,
    and cannot be read past before 4.1 (an error)."""
    v = check_version(version)
    reader = PayloadReader(payload, "MODELDEF")
    bodies: list[RigidBodyDescription] = []
    marker_sets: list[tuple[str, tuple[str, ...]]] = []
    cameras: list[CameraDescription] = []
    force_plates: list[ForcePlateDescription] = []
    devices: list[DeviceDescription] = []
    skipped: list[int] = []
    for _ in range(reader.count("dataset", 4)):
        (kind,) = reader.unpack("i", "dataset type")
        size = reader.unpack("i", "dataset size")[0] if v >= (4, 1, 0, 0) else None
        start = reader.offset
        if kind == DatasetType.RIGID_BODY:
            bodies.append(_read_rigid_body_description(reader, v))
        elif kind == DatasetType.MARKER_SET:
            name = reader.cstring("marker set name")
            marker_sets.append((name, _read_names(reader, "marker name")))
        elif kind == DatasetType.SKELETON:
            reader.cstring("skeleton name")
            reader.unpack("i", "skeleton id")
            for _ in range(reader.count("skeleton bone", 25)):
                _read_rigid_body_description(reader, v)
        elif kind == DatasetType.CAMERA:
            cameras.append(_read_camera_description(reader))
        elif kind == DatasetType.FORCE_PLATE:
            force_plates.append(_read_force_plate_description(reader))
        elif kind == DatasetType.DEVICE:
            devices.append(_read_device_description(reader))
        elif size is not None:
            reader._take(size, f"dataset of type {kind}")
            skipped.append(kind)
        else:
            raise NatNetProtocolError(f"MODELDEF: dataset type {kind} at offset {start - 4} is not supported "
                                      f"in NatNet {format_version(v)} (no dataset sizes before 4.1)")
        if size is not None and reader.offset - start != size:
            raise NatNetProtocolError(f"MODELDEF: dataset of type {kind} at offset {start} announces {size} bytes, "
                                      f"holds {reader.offset - start}")
    return ModelDefinitions(tuple(bodies), tuple(marker_sets), tuple(skipped), tuple(cameras), tuple(force_plates),
                            tuple(devices))
