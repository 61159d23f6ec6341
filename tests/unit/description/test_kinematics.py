"""Perception's camera chain against independent ones: the harvest arm's batched numpy
kinematics, and the URDF's joint origins multiplied out here."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import description
from description.kinematics import base_in_map, nominal_camera_in_tcp, tcp_in_base
from schemas.geometry import Pose2D
from services.harvest.arm.kinematics import arm_kinematics


def _origin(joint) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("xyz", joint.rpy).as_matrix()
    out[:3, 3] = joint.xyz
    return out


def _link(parent: str, child: str) -> np.ndarray:
    (joint,) = [j for j in description.urdf_joints().values()
                if (j.parent, j.child) == (parent, child)]
    return _origin(joint)


def test_the_tcp_agrees_with_the_arms_own_kinematics() -> None:
    arm = arm_kinematics()
    mount = _link(description.BASE_FRAME, description.ARM_BASE_FRAME)
    for q in np.random.default_rng(0).uniform(-2.0, 2.0, (20, 6)):
        positions, rotations = arm.tool_pose(q[None])
        want = np.eye(4)
        want[:3, :3], want[:3, 3] = rotations[0], positions[0]
        np.testing.assert_allclose(tcp_in_base(q), mount @ want, atol=1e-9)


def test_the_nominal_mount_is_the_urdfs() -> None:
    want = (np.linalg.inv(_link("link6", description.TOOL_FRAME))
            @ _link("link6", "camera_link")
            @ _link("camera_link", description.CAMERA_OPTICAL_FRAME))
    np.testing.assert_allclose(nominal_camera_in_tcp(), want, atol=1e-12)


def test_the_base_pose_turns_about_z_at_the_base_links_height() -> None:
    pose = base_in_map(Pose2D(x=1.0, y=2.0, yaw=np.pi / 2))
    np.testing.assert_allclose(pose[:3, 3], [1.0, 2.0, description.BASE_LINK_HEIGHT])
    assert pose[:3, :3] @ np.array([1.0, 0.0, 0.0]) == pytest.approx([0.0, 1.0, 0.0])
