"""The robot description: one URDF (Husky base + Indy7 arm + D435i + lidar) and its key figures.

The URDF is the single source of the kinematics; the simulator loads it, and Pinocchio reads the
same file for the reachability map. The figures here are the Husky's published limits
(docs/ROBOT.md) that no URDF field carries.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from schemas.sim import ARM_JOINTS

URDF_PATH = Path(__file__).resolve().parent / "indy7_husky.urdf"

BASE_FRAME = "base_link"
ARM_BASE_FRAME = "link0"
TOOL_FRAME = "tcp"
CAMERA_OPTICAL_FRAME = "camera_color_optical_frame"
LIDAR_FRAME = "laser"

# Husky A200 (ROBOT.md)
BASE_LINK_HEIGHT = 0.132
WHEEL_RADIUS = 0.1651
EFFECTIVE_TRACK = 0.555
MAX_LINEAR_SPEED = 1.0
MAX_LINEAR_ACCEL = 3.0
MAX_ANGULAR_SPEED = 2.0
MAX_ANGULAR_ACCEL = 6.0
# Every arm joint's acceleration limit (rad/s^2; the URDF has none): what the simulator plays
# and the pick's timing plans under.
ARM_MAX_ACCEL = 4.0

# Where link0 sits in base_link: on the top plate, 0.39 m forward, 0.38 m above the ground.
ARM_MOUNT_XYZ = (0.39, 0.0, 0.248)
SHOULDER_HEIGHT_IN_LINK0 = 0.2995  # joint0 (0.0775) + joint1 (0.222) origins in ROBOT.md

# The arm folded back over the base while driving (joint0..joint5, rad): upper arm leaning back,
# forearm folded forward above the bin, camera looking ahead. Its highest point is 0.94 m above
# the ground and every non-adjacent pair of links is at least 6 cm apart.
STOW_JOINTS = (0.0, 1.6, -2.6, 0.0, -0.6, 0.0)

# The harvest bin: a link of the URDF whose collision box is the bin (see bin_box()).
BIN_LINK = "fruit_bin"
# The flange link that carries the gripper's palm and fingers (see jaws()).
GRIPPER_LINK = "link6"


@dataclass(frozen=True)
class UrdfJoint:
    """One joint of the URDF, as written there (origin in the parent link's frame)."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float | None
    upper: float | None
    velocity: float | None
    effort: float | None


@dataclass(frozen=True)
class UrdfBox:
    """A box collision element of a link: full edge lengths and its origin in the link frame."""

    size: tuple[float, float, float]
    xyz: tuple[float, float, float]


def _floats(element: ET.Element, path: str, attribute: str, default: str) -> tuple[float, ...]:
    """A space-separated float attribute of the child at `path`, or `default` where absent."""
    child = element.find(path)
    text = child.get(attribute) if child is not None else None
    return tuple(float(x) for x in (text or default).split())


def _limit(element: ET.Element, attribute: str) -> float | None:
    value = _floats(element, "limit", attribute, "nan")[0]
    return None if value != value else value  # NaN: the URDF does not give this limit


def _link_name(element: ET.Element, path: str) -> str:
    child = element.find(path)
    return child.get("link", "") if child is not None else ""


@cache
def _urdf_root() -> ET.Element:
    return ET.parse(URDF_PATH).getroot()


@cache
def urdf_joints() -> dict[str, UrdfJoint]:
    """Every joint of the URDF by name, in file order."""
    joints = {}
    for element in _urdf_root().iter("joint"):
        name = element.get("name", "")
        joints[name] = UrdfJoint(
            name=name,
            type=element.get("type", ""),
            parent=_link_name(element, "parent"),
            child=_link_name(element, "child"),
            xyz=_floats(element, "origin", "xyz", "0 0 0"),  # type: ignore[arg-type]
            rpy=_floats(element, "origin", "rpy", "0 0 0"),  # type: ignore[arg-type]
            axis=_floats(element, "axis", "xyz", "1 0 0"),  # type: ignore[arg-type]
            lower=_limit(element, "lower"),
            upper=_limit(element, "upper"),
            velocity=_limit(element, "velocity"),
            effort=_limit(element, "effort"),
        )
    return joints


def arm_joint_limits() -> tuple[tuple[float, float], ...]:
    """(lower, upper) in radians for joint0..joint5."""
    joints = urdf_joints()
    return tuple((joints[n].lower or 0.0, joints[n].upper or 0.0) for n in ARM_JOINTS)


def arm_max_velocities() -> tuple[float, ...]:
    """The URDF velocity limit of joint0..joint5 (rad/s)."""
    joints = urdf_joints()
    return tuple(joints[n].velocity or 0.0 for n in ARM_JOINTS)


def collision_boxes(link: str) -> list[UrdfBox]:
    """Every box collision element of `link`, in file order."""
    return [UrdfBox(size=_floats(collision, "geometry/box", "size", ""),  # type: ignore[arg-type]
                    xyz=_floats(collision, "origin", "xyz", "0 0 0"))  # type: ignore[arg-type]
            for element in _urdf_root().iter("link") if element.get("name") == link
            for collision in element.iter("collision")
            if collision.find("geometry/box") is not None]


def collision_box(link: str) -> UrdfBox:
    """The first box collision element of `link`."""
    boxes = collision_boxes(link)
    if not boxes:
        raise KeyError(f"link {link!r} has no box collision in {URDF_PATH.name}")
    return boxes[0]


@dataclass(frozen=True)
class Jaws:
    """The gripper's palm and fingers in the tcp frame. The tcp_joint only shifts the flange's
    frame along its z, and the fingers stand out of the palm along +z either side of the tcp:
    tcp z is the approach axis, y the direction the fingers close along, x their width."""

    palm_z: float  # the palm's face, behind the tcp (negative)
    tip_z: float  # the fingers' tips, ahead of it
    gap_m: float  # between the fingers' inner faces
    pad_width_m: float  # of a finger, across the closing direction (along x)

    @property
    def depth_m(self) -> float:
        """How far the fingers reach out of the palm."""
        return self.tip_z - self.palm_z


@cache
def jaws() -> Jaws:
    """The jaws as the URDF draws them: the palm is GRIPPER_LINK's box on its axis, the fingers
    its boxes off it."""
    tcp = urdf_joints()["tcp_joint"]
    if tcp.parent != GRIPPER_LINK or tcp.rpy != (0.0, 0.0, 0.0) or tcp.xyz[:2] != (0.0, 0.0):
        raise ValueError("the tcp must sit on the gripper link's z axis, unturned")
    boxes = collision_boxes(GRIPPER_LINK)
    palm = next(b for b in boxes if b.xyz[1] == 0.0)
    fingers = [b for b in boxes if b.xyz[1] != 0.0]
    inner = min(abs(f.xyz[1]) - f.size[1] / 2 for f in fingers)
    return Jaws(palm_z=palm.xyz[2] + palm.size[2] / 2 - tcp.xyz[2],
                tip_z=min(f.xyz[2] + f.size[2] / 2 for f in fingers) - tcp.xyz[2],
                gap_m=2 * inner, pad_width_m=min(f.size[0] for f in fingers))


def bin_box() -> UrdfBox:
    """The harvest bin in the fruit_bin link's frame."""
    return collision_box(BIN_LINK)
