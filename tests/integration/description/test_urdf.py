"""The URDF loaded in PyBullet against ROBOT.md: arm kinematics, limits and masses, the stow pose
(the figures description/ reads from the file: tests/unit/description/test_urdf.py)."""

from __future__ import annotations

import itertools

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

import description
from schemas import footprint
from schemas.sim import ARM_JOINTS

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def robot():
    client = BulletClient(pybullet.DIRECT)
    body = client.loadURDF(str(description.URDF_PATH), useFixedBase=True,
                           basePosition=[0, 0, description.BASE_LINK_HEIGHT])
    links = {"base_link": -1}
    joints = {}
    for i in range(client.getNumJoints(body)):
        info = client.getJointInfo(body, i)
        links[info[12].decode()] = i
        joints[info[1].decode()] = i
    yield client, body, links, joints
    client.disconnect()


def _set_arm(robot, q) -> None:
    client, body, _, joints = robot
    for name, value in zip(ARM_JOINTS, q, strict=True):
        client.resetJointState(body, joints[name], value)


def _in_link0(robot, link: str) -> tuple[np.ndarray, np.ndarray]:
    """Position and rotation matrix of `link` in link0."""
    client, body, links, _ = robot
    base = client.getLinkState(body, links["link0"], computeForwardKinematics=True)
    state = client.getLinkState(body, links[link], computeForwardKinematics=True)
    inv_pos, inv_orn = client.invertTransform(base[4], base[5])
    pos, orn = client.multiplyTransforms(inv_pos, inv_orn, state[4], state[5])
    return np.array(pos), np.array(client.getMatrixFromQuaternion(orn)).reshape(3, 3)


def test_flange_at_zero_pose(robot) -> None:
    _set_arm(robot, [0.0] * 6)
    position, _ = _in_link0(robot, "link6")
    np.testing.assert_allclose(position, [0.0, -0.1865, 1.2675], atol=1e-3)


def test_tcp_in_the_bent_pose(robot) -> None:
    _set_arm(robot, [0.0, 0.0, -1.57, 0.0, -1.57, 0.0])
    position, _ = _in_link0(robot, "tcp")
    np.testing.assert_allclose(position, [0.350, -0.1865, 0.522], atol=5e-3)


def test_joint_axes_at_zero_pose(robot) -> None:
    _set_arm(robot, [0.0] * 6)
    expected = [(0, 0, 1), (0, -1, 0), (0, -1, 0), (0, 0, 1), (0, -1, 0), (0, 0, 1)]
    for i, axis in enumerate(expected):
        _, rotation = _in_link0(robot, f"link{i + 1}")  # a joint turns its child about its z
        np.testing.assert_allclose(rotation[:, 2], axis, atol=1e-6)


def test_limits_velocities_and_masses_match_robot_md(robot) -> None:
    client, body, links, _ = robot
    assert description.arm_max_velocities() == (2.6179939,) * 3 + (3.1415927,) * 3
    assert description.arm_joint_limits()[5] == (-3.7524579, 3.7524579)
    assert all(lim == (-3.0543262, 3.0543262) for lim in description.arm_joint_limits()[:5])
    efforts = [description.urdf_joints()[n].effort for n in ARM_JOINTS]
    assert efforts == [431.97, 431.97, 197.23, 79.79, 79.79, 79.79]
    masses = [client.getDynamicsInfo(body, links[f"link{i}"])[0] for i in range(7)]
    np.testing.assert_allclose(masses, [1.670, 11.444, 5.848, 2.682, 2.130, 2.224, 0.383])


def test_chassis_stands_on_the_ground(robot) -> None:
    client, body, links, _ = robot
    lowest_wheel = min(client.getAABB(body, links[f"{w}_wheel"])[0][2]
                       for w in ("front_left", "front_right", "rear_left", "rear_right"))
    assert lowest_wheel == pytest.approx(0.0, abs=5e-3)  # AABBs carry a few mm of margin
    assert client.getAABB(body, -1)[0][2] > 0.05  # the chassis clears the ground


def _rigid_group(link: str) -> str:
    """The link a chain of fixed joints hangs `link` from."""
    joints = description.urdf_joints().values()
    while (parent := next((j.parent for j in joints if j.child == link and j.type == "fixed"),
                          None)) is not None:
        link = parent
    return link


def test_stow_pose_is_within_limits_low_and_collision_free(robot) -> None:
    client, body, links, _ = robot
    stow = description.STOW_JOINTS
    for q, (lower, upper) in zip(stow, description.arm_joint_limits(), strict=True):
        assert lower <= q <= upper
    _set_arm(robot, stow)
    group = {name: _rigid_group(name) for name in links}
    moving = [j for j in description.urdf_joints().values() if j.type != "fixed"]
    adjacent = {frozenset((group[j.parent], j.child)) for j in moving}
    for a, b in itertools.combinations(links, 2):
        if group[a] == group[b] or frozenset((group[a], group[b])) in adjacent:
            continue
        close = client.getClosestPoints(body, body, 0.02, links[a], links[b])
        assert not close, f"{a} and {b} are within 2 cm in the stow pose"
    arm = [name for name in links if group[name] != "base_link"]
    top = max(client.getAABB(body, links[name])[1][2] for name in arm)
    assert top <= 1.1
    half_length = footprint.FOOTPRINT_LENGTH / 2
    for name in arm:  # folded over the base, not hanging out in front of it
        low, high = client.getAABB(body, links[name])
        assert -half_length <= low[0] and high[0] <= half_length + 0.01, name
