"""Rigid transforms (a translation and a 3x3 rotation matrix), and the URDF's joint transforms.

The sim loop composes a dozen transforms per state message (every arm joint's, the base's) and
one per carried fruit per step, so the arithmetic is plain 3x3 matrices: scipy's `Rotation`
costs ~20 µs an operation on one rotation, which made a state message's transforms 0.55 ms.
`rotation` still gives a scipy `Rotation` for the code that wants one, off the loop.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from scipy.spatial.transform import Rotation

from description import UrdfJoint
from schemas.geometry import Pose2D


class Transform:
    __slots__ = ("matrix", "translation")

    def __init__(self, translation, rotation: Rotation | np.ndarray) -> None:
        """`rotation`: a scipy Rotation or a 3x3 rotation matrix."""
        self.translation = np.asarray(translation, float)
        self.matrix = (rotation.as_matrix() if isinstance(rotation, Rotation)
                       else np.asarray(rotation, float))

    @classmethod
    def from_pose(cls, position, quaternion_xyzw) -> Transform:
        return cls(position, quaternion_matrix(quaternion_xyzw))

    @classmethod
    def planar(cls, pose: Pose2D, z: float = 0.0) -> Transform:
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        return cls(np.array([pose.x, pose.y, z]),
                   np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))

    def __mul__(self, other: Transform) -> Transform:
        return Transform(self.translation + self.matrix @ other.translation,
                         self.matrix @ other.matrix)

    def inverse(self) -> Transform:
        inverse = self.matrix.T
        return Transform(-(inverse @ self.translation), inverse)

    def apply(self, point) -> np.ndarray:
        """A point (3,) or points (n, 3) moved by this transform."""
        return self.translation + np.asarray(point, float) @ self.matrix.T

    @property
    def rotation(self) -> Rotation:
        return Rotation.from_matrix(self.matrix)

    @property
    def quaternion(self) -> np.ndarray:
        return matrix_quaternion(self.matrix)


def quaternion_matrix(quaternion_xyzw) -> np.ndarray:
    """The rotation matrix of a quaternion (normalised first, as scipy does)."""
    x, y, z, w = (float(v) for v in quaternion_xyzw)
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n
    return np.array([
        [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
        [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
        [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)]])


def quaternion_product(a, b) -> tuple[float, float, float, float]:
    """The Hamilton product a * b of two quaternions (x, y, z, w): b's rotation, then a's."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def matrix_quaternion(matrix: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w) of a rotation matrix, with w >= 0. Shepperd's method:
    from the largest of the four diagonal combinations, so no division by a small number."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = matrix.tolist()
    trace = m00 + m11 + m22
    if trace >= max(m00, m11, m22):
        r = math.sqrt(1.0 + trace) * 2
        q = ((m21 - m12) / r, (m02 - m20) / r, (m10 - m01) / r, 0.25 * r)
    elif m00 >= m11 and m00 >= m22:
        r = math.sqrt(1.0 + m00 - m11 - m22) * 2
        q = (0.25 * r, (m01 + m10) / r, (m02 + m20) / r, (m21 - m12) / r)
    elif m11 >= m22:
        r = math.sqrt(1.0 + m11 - m00 - m22) * 2
        q = ((m01 + m10) / r, 0.25 * r, (m12 + m21) / r, (m02 - m20) / r)
    else:
        r = math.sqrt(1.0 + m22 - m00 - m11) * 2
        q = ((m02 + m20) / r, (m12 + m21) / r, 0.25 * r, (m10 - m01) / r)
    out = np.array(q)
    return -out if out[3] < 0 else out


@cache
def joint_origin(joint: UrdfJoint) -> Transform:
    """Parent link to child link at the joint's zero (computed once per joint)."""
    return Transform(np.array(joint.xyz), Rotation.from_euler("xyz", joint.rpy))
