"""Where the camera is (for perception and the view planner): base_link -> tcp by the URDF's
forward kinematics at the image's joint angles (Pinocchio), then tcp -> camera by the hand-eye
calibration, then map <- base_link by the robot's own pose estimate. The URDF's camera mount is
only the starting guess before a calibration."""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin

import description
from schemas.geometry import Pose2D


@cache
def _model() -> tuple[pin.Model, int, int]:
    model = pin.buildModelFromUrdf(str(description.URDF_PATH))
    return (model, model.getFrameId(description.TOOL_FRAME),
            model.getFrameId(description.CAMERA_OPTICAL_FRAME))


def tcp_in_base(joints: np.ndarray) -> np.ndarray:
    """The tcp in base_link (4x4) at the six arm joint angles (rad)."""
    model, tcp, _ = _model()
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(joints, float))
    return np.array(data.oMf[tcp].homogeneous)


def nominal_camera_in_tcp() -> np.ndarray:
    """The URDF's optical frame in the tcp frame (4x4): the camera mount as designed."""
    model, tcp, camera = _model()
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return np.array((data.oMf[tcp].inverse() * data.oMf[camera]).homogeneous)


def base_in_map(pose: Pose2D) -> np.ndarray:
    """base_link in map (4x4) from the planar pose estimate."""
    c, s = np.cos(pose.yaw), np.sin(pose.yaw)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    out[:2, 3] = pose.x, pose.y
    out[2, 3] = description.BASE_LINK_HEIGHT
    return out
