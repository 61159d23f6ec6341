"""The sim's transforms against scipy's rotations (an independent computation)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from description import urdf_joints
from schemas.base import Time
from schemas.geometry import FrameTransform, Pose2D
from schemas.sim import ARM_JOINTS
from services.sim.frames import Transform, matrix_quaternion, quaternion_product
from services.sim.messages import arm_transforms

RNG = np.random.default_rng(7)
ROTATIONS = Rotation.random(200, random_state=11)


@pytest.mark.parametrize("index", range(0, 200, 7))
def test_a_quaternion_goes_to_the_matrix_scipy_gives_and_back(index: int) -> None:
    rotation = ROTATIONS[index]
    transform = Transform.from_pose(RNG.normal(size=3), rotation.as_quat())
    assert np.allclose(transform.matrix, rotation.as_matrix(), atol=1e-12)
    quaternion = transform.quaternion
    assert quaternion[3] >= 0 and np.isclose(np.linalg.norm(quaternion), 1.0)
    assert np.allclose(Rotation.from_quat(quaternion).as_matrix(), rotation.as_matrix(),
                       atol=1e-12)


def test_half_turns_keep_their_quaternion() -> None:
    """Shepperd's branches: the trace is lowest for half turns about each axis."""
    for axis in np.eye(3):
        rotation = Rotation.from_rotvec(np.pi * axis)
        assert np.allclose(np.abs(matrix_quaternion(rotation.as_matrix())),
                           np.abs(rotation.as_quat()), atol=1e-12)


def test_composition_inverse_and_points_match_scipy() -> None:
    a = Transform(RNG.normal(size=3), ROTATIONS[1])
    b = Transform(RNG.normal(size=3), ROTATIONS[2])
    points = RNG.normal(size=(5, 3))
    ab = a * b
    expected = a.translation + ROTATIONS[1].apply(b.translation + ROTATIONS[2].apply(points))
    assert np.allclose(ab.apply(points), expected, atol=1e-12)
    assert np.allclose(ab.apply(points[0]), expected[0], atol=1e-12)
    identity = ab * ab.inverse()
    assert np.allclose(identity.matrix, np.eye(3), atol=1e-12)
    assert np.allclose(identity.translation, 0.0, atol=1e-12)


def test_a_planar_pose_is_a_turn_about_z() -> None:
    transform = Transform.planar(Pose2D(x=1.0, y=-2.0, yaw=2.5), z=0.3)
    assert np.allclose(transform.matrix, Rotation.from_euler("z", 2.5).as_matrix(), atol=1e-12)
    assert np.allclose(transform.translation, [1.0, -2.0, 0.3])


@pytest.mark.parametrize("index", range(0, 200, 23))
def test_a_quaternion_product_composes_as_scipy_does(index: int) -> None:
    a, b = ROTATIONS[index], ROTATIONS[(index + 1) % 200]
    product = Rotation.from_quat(quaternion_product(a.as_quat(), b.as_quat()))
    assert np.allclose(product.as_matrix(), (a * b).as_matrix(), atol=1e-12)


def test_each_arm_joint_turns_its_link_about_the_joints_axis() -> None:
    joints = urdf_joints()
    positions = RNG.uniform(-3.0, 3.0, size=len(ARM_JOINTS)).tolist()
    stamp = Time(sec=3, nsec=5)
    sent = [FrameTransform.model_validate(t) for t in arm_transforms(positions, stamp)]
    for name, position, transform in zip(ARM_JOINTS, positions, sent, strict=True):
        joint = joints[name]
        assert (transform.parent_frame_id, transform.child_frame_id) == (joint.parent, joint.child)
        assert transform.timestamp == stamp
        expected = Rotation.from_euler("xyz", joint.rpy) * Rotation.from_rotvec(
            np.array(joint.axis) / np.linalg.norm(joint.axis) * position)
        q = transform.rotation
        assert np.allclose(Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix(),
                           expected.as_matrix(), atol=1e-12)
        t = transform.translation
        assert np.allclose([t.x, t.y, t.z], joint.xyz, atol=1e-12)
