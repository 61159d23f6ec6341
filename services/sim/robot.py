"""The robot in PyBullet: loaded from the URDF, base and arm placed kinematically."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pybullet_utils.bullet_client import BulletClient
from scipy.spatial.transform import Rotation

import description
from schemas.geometry import Pose2D
from schemas.sim import ARM_JOINTS
from services.sim.scene import ROBOT, set_group

BASE_LINK = -1  # PyBullet's index of the root link


class Robot:
    def __init__(self, client: BulletClient, start: Pose2D, arm: Sequence[float]) -> None:
        self.client = client
        # Fixed base: nothing is ever stepped, the simulator places base and joints itself.
        self.body = client.loadURDF(str(description.URDF_PATH), useFixedBase=True)
        self.links = {description.BASE_FRAME: BASE_LINK}
        joints_by_name = {}
        for index in range(client.getNumJoints(self.body)):
            info = client.getJointInfo(self.body, index)
            joints_by_name[info[1].decode()] = index
            self.links[info[12].decode()] = index
        self.arm_indices = [joints_by_name[name] for name in ARM_JOINTS]
        self.link_names = {index: name for name, index in self.links.items()}
        for index in self.links.values():
            set_group(client, self.body, ROBOT, index)
        self.set_base(start)
        self.set_arm(arm)

    def set_base(self, pose: Pose2D) -> None:
        """base_link at (x, y) on the ground plane's wheel height, turned by yaw."""
        self.client.resetBasePositionAndOrientation(
            self.body, [pose.x, pose.y, description.BASE_LINK_HEIGHT],
            Rotation.from_euler("z", pose.yaw).as_quat().tolist())

    def set_arm(self, positions: Sequence[float], velocities: Sequence[float] | None = None
                ) -> None:
        velocities = velocities if velocities is not None else [0.0] * len(positions)
        for index, q, dq in zip(self.arm_indices, positions, velocities, strict=True):
            self.client.resetJointState(self.body, index, float(q), float(dq))

    def arm_positions(self) -> np.ndarray:
        states = self.client.getJointStates(self.body, self.arm_indices)
        return np.array([s[0] for s in states])

    def link_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World (position, quaternion xyzw) of a URDF link frame."""
        index = self.links[name]
        if index == BASE_LINK:
            position, orientation = self.client.getBasePositionAndOrientation(self.body)
        else:
            state = self.client.getLinkState(self.body, index, computeForwardKinematics=True)
            position, orientation = state[4], state[5]
        return np.array(position), np.array(orientation)
