"""The UR10 arm as described by the example-robot-data URDF (the controller's Pinocchio model).

Only what the plant needs is read: the joint origins, axes and limits of the six revolute joints, the
link inertials and collision meshes, and the ``tool0`` placement. Nothing is retyped by hand, so the
MuJoCo model and the controller's Pinocchio model share one source of truth.
"""

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from mm_description.urdf import ur10_urdf_path
from simplant.errors import PlantError
from simplant.pose import Pose, Vec3
from simplant.robot import ARM_JOINT_NAMES, TOOL_FRAME
from stackbase.errors import DescriptionError

URDF_SUFFIX = PurePosixPath("robots/ur_description/urdf/ur10_robot.urdf")
BASE_LINK = "base_link"


@dataclass(frozen=True)
class UrdfInertial:
    """Mass properties of one link.

    mass_kg: mass [kg]; com: the inertial frame in the link frame; full_inertia: (ixx, iyy, izz, ixy,
    ixz, iyz) about the centre of mass in the inertial frame [kg m^2] (MuJoCo's ``fullinertia`` order).
    """

    mass_kg: float
    com: Pose
    full_inertia: tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class UrdfLink:
    """A rigid link: its name, mass properties and collision mesh file (None if it has none)."""

    name: str
    inertial: UrdfInertial
    collision_mesh: Path | None


@dataclass(frozen=True)
class UrdfJoint:
    """A revolute joint: child link frame in the parent link frame at zero angle, axis in the child frame.

    lower_rad/upper_rad: position limits [rad]; effort_nm: torque limit [N m].
    """

    name: str
    parent: str
    child: str
    origin: Pose
    axis: Vec3
    lower_rad: float
    upper_rad: float
    effort_nm: float


@dataclass(frozen=True)
class Ur10Description:
    """The kinematic chain ``base_link`` → ``wrist_3_link`` with ``tool0`` and the file it came from.

    links: base_link then the child link of each joint, in chain order; joints: in ``ARM_JOINT_NAMES``
    order; tool0: placement of ``tool0`` in the last link's frame.
    """

    urdf_path: Path
    links: tuple[UrdfLink, ...]
    joints: tuple[UrdfJoint, ...]
    tool0: Pose


def find_ur10_urdf() -> Path:
    """The UR10 URDF of example-robot-data, the same file the controller's Pinocchio model loads."""
    try:
        return ur10_urdf_path()
    except DescriptionError as exc:
        raise PlantError(str(exc)) from exc


@functools.cache
def load_ur10_description() -> Ur10Description:
    """Parse the installed UR10 URDF (once per process)."""
    urdf_path = find_ur10_urdf()
    package_share = urdf_path.parents[len(URDF_SUFFIX.parts) - 1]
    root = ET.parse(urdf_path).getroot()
    links = {el.get("name", ""): el for el in root.findall("link")}
    joints = {el.get("name", ""): el for el in root.findall("joint")}

    chain_joints = []
    parent = BASE_LINK
    for name in ARM_JOINT_NAMES:
        joint = _parse_joint(_require(joints, name, "joint", urdf_path))
        if joint.parent != parent:
            raise PlantError(f"{urdf_path}: joint '{name}' has parent '{joint.parent}', expected '{parent}'")
        chain_joints.append(joint)
        parent = joint.child

    tool_joints = [el for el in joints.values() if _child(el) == TOOL_FRAME and _parent(el) == parent]
    if len(tool_joints) != 1:
        raise PlantError(f"{urdf_path}: expected one fixed joint '{parent}' → '{TOOL_FRAME}'")

    link_names = [BASE_LINK] + [joint.child for joint in chain_joints]
    chain_links = tuple(
        _parse_link(_require(links, name, "link", urdf_path), package_share) for name in link_names
    )
    return Ur10Description(
        urdf_path=urdf_path,
        links=chain_links,
        joints=tuple(chain_joints),
        tool0=_parse_origin(tool_joints[0].find("origin")),
    )


def _require(elements: dict[str, ET.Element], name: str, kind: str, urdf_path: Path) -> ET.Element:
    if name not in elements:
        raise PlantError(f"{urdf_path}: no {kind} '{name}'; it has {sorted(elements)}")
    return elements[name]


def _parent(joint: ET.Element) -> str:
    return _attr(joint.find("parent"), "link")


def _child(joint: ET.Element) -> str:
    return _attr(joint.find("child"), "link")


def _attr(element: ET.Element | None, name: str, default: str | None = None) -> str:
    value = None if element is None else element.get(name, default)
    if value is None:
        raise PlantError(f"URDF element is missing attribute '{name}'")
    return value


def _floats(text: str, count: int) -> tuple[float, ...]:
    values = tuple(float(v) for v in text.split())
    if len(values) != count:
        raise PlantError(f"URDF value '{text}' should hold {count} numbers")
    return values


def _parse_origin(origin: ET.Element | None) -> Pose:
    xyz = _floats(_attr(origin, "xyz", "0 0 0"), 3) if origin is not None else (0.0, 0.0, 0.0)
    rpy = _floats(_attr(origin, "rpy", "0 0 0"), 3) if origin is not None else (0.0, 0.0, 0.0)
    return Pose.from_xyz_rpy((xyz[0], xyz[1], xyz[2]), (rpy[0], rpy[1], rpy[2]))


def _parse_joint(element: ET.Element) -> UrdfJoint:
    name = _attr(element, "name")
    if _attr(element, "type") != "revolute":
        raise PlantError(f"UR10 joint '{name}' should be revolute")
    axis = _floats(_attr(element.find("axis"), "xyz"), 3)
    limit = element.find("limit")
    return UrdfJoint(
        name=name,
        parent=_parent(element),
        child=_child(element),
        origin=_parse_origin(element.find("origin")),
        axis=(axis[0], axis[1], axis[2]),
        lower_rad=float(_attr(limit, "lower")),
        upper_rad=float(_attr(limit, "upper")),
        effort_nm=float(_attr(limit, "effort")),
    )


def _parse_link(element: ET.Element, package_share: Path) -> UrdfLink:
    name = _attr(element, "name")
    inertial = element.find("inertial")
    if inertial is None:
        raise PlantError(f"UR10 link '{name}' has no <inertial>")
    inertia = inertial.find("inertia")
    ixx, iyy, izz, ixy, ixz, iyz = (
        float(_attr(inertia, k)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    )
    mesh = element.find("collision/geometry/mesh")
    return UrdfLink(
        name=name,
        inertial=UrdfInertial(
            mass_kg=float(_attr(inertial.find("mass"), "value")),
            com=_parse_origin(inertial.find("origin")),
            full_inertia=(ixx, iyy, izz, ixy, ixz, iyz),
        ),
        collision_mesh=None if mesh is None else _resolve_package_uri(_attr(mesh, "filename"), package_share),
    )


def _resolve_package_uri(uri: str, package_share: Path) -> Path:
    """Map ``package://<package>/<relative>`` to ``<package_share>/<relative>``."""
    prefix = f"package://{package_share.name}/"
    if not uri.startswith(prefix):
        raise PlantError(f"mesh '{uri}' is not inside the package '{package_share.name}'")
    path = package_share / uri.removeprefix(prefix)
    if not path.is_file():
        raise PlantError(f"mesh file '{path}' does not exist")
    return path
