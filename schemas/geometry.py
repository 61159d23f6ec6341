"""Geometry in the REP 103 convention: metres, radians, x forward, y left, z up."""

from __future__ import annotations

import math

from pydantic import Field

from schemas.base import Strict, Time

Finite = Field(allow_inf_nan=False)


class Vector3(Strict):
    x: float = Finite
    y: float = Finite
    z: float = Finite


class Quaternion(Strict):
    """Rotation as x, y, z, w (the order ROS, Foxglove and scipy use)."""

    x: float = Field(default=0.0, allow_inf_nan=False)
    y: float = Field(default=0.0, allow_inf_nan=False)
    z: float = Field(default=0.0, allow_inf_nan=False)
    w: float = Field(default=1.0, allow_inf_nan=False)

    @classmethod
    def from_yaw(cls, yaw: float) -> Quaternion:
        return cls(z=math.sin(yaw / 2), w=math.cos(yaw / 2))

    def yaw(self) -> float:
        return math.atan2(2 * (self.w * self.z + self.x * self.y),
                          1 - 2 * (self.y * self.y + self.z * self.z))


class Pose(Strict):
    position: Vector3
    orientation: Quaternion = Quaternion()


class Pose2D(Strict):
    """A planar pose: the Husky cannot change height, roll or pitch."""

    x: float = Finite
    y: float = Finite
    yaw: float = Finite


class Twist2D(Strict):
    linear: float = Finite
    angular: float = Finite


class FrameTransform(Strict):
    """Field for field Foxglove's `foxglove.FrameTransform`, so recordings show the tree."""

    timestamp: Time
    parent_frame_id: str
    child_frame_id: str
    translation: Vector3
    rotation: Quaternion


def wrap_angle(angle: float) -> float:
    """Angle in [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """Pose b, given in frame a, expressed in a's parent frame."""
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    return Pose2D(x=a.x + c * b.x - s * b.y, y=a.y + s * b.x + c * b.y,
                  yaw=wrap_angle(a.yaw + b.yaw))
