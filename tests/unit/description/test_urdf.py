"""The figures description/ reads from the URDF file agree with the ones it keeps (the URDF in
PyBullet, against ROBOT.md: tests/integration/description/test_urdf.py)."""

from __future__ import annotations

import pytest

import description
from schemas import footprint


def test_urdf_agrees_with_description_figures() -> None:
    joints = description.urdf_joints()
    assert joints["arm_mount"].xyz == description.ARM_MOUNT_XYZ
    assert joints["arm_mount"].parent == description.BASE_FRAME
    assert joints["tcp_joint"].xyz == (0.0, 0.0, 0.06)
    chassis = description.collision_box(description.BASE_FRAME)
    assert chassis.size[:2] == (footprint.FOOTPRINT_LENGTH, footprint.FOOTPRINT_WIDTH)
    wheel_z = joints["front_left_wheel_joint"].xyz[2]
    wheel_centre_height = wheel_z + description.BASE_LINK_HEIGHT
    assert wheel_centre_height == pytest.approx(description.WHEEL_RADIUS, abs=1e-3)
    laser_z = joints["laser_joint"].xyz[2] + description.BASE_LINK_HEIGHT
    assert laser_z == pytest.approx(0.30, abs=0.01)
