"""Rigid transforms as (translation, quaternion xyzw) pairs, and the URDF's joint transforms."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
from scipy.spatial.transform import Rotation

from description import UrdfJoint
from schemas.geometry import Pose2D


@dataclass(frozen=True)
class Transform:
    translation: np.ndarray
    rotation: Rotation

    @classmethod
    def from_pose(cls, position, quaternion_xyzw) -> Transform:
        return cls(np.asarray(position, float), Rotation.from_quat(quaternion_xyzw))

    @classmethod
    def planar(cls, pose: Pose2D, z: float = 0.0) -> Transform:
        return cls(np.array([pose.x, pose.y, z]), Rotation.from_euler("z", pose.yaw))

    def __mul__(self, other: Transform) -> Transform:
        return Transform(self.translation + self.rotation.apply(other.translation),
                         self.rotation * other.rotation)

    def inverse(self) -> Transform:
        inverse = self.rotation.inv()
        return Transform(-inverse.apply(self.translation), inverse)

    def apply(self, point) -> np.ndarray:
        return self.translation + self.rotation.apply(np.asarray(point, float))

    @property
    def quaternion(self) -> np.ndarray:
        return self.rotation.as_quat()


@cache
def joint_origin(joint: UrdfJoint) -> Transform:
    """Parent link to child link at the joint's zero (computed once per joint)."""
    return Transform(np.array(joint.xyz), Rotation.from_euler("xyz", joint.rpy))


def joint_transform(joint: UrdfJoint, position: float) -> Transform:
    """Parent link to child link of a revolute joint turned to `position`."""
    turn = Rotation.from_rotvec(np.array(joint.axis) * position)
    return joint_origin(joint) * Transform(np.zeros(3), turn)
