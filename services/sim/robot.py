"""The robot in PyBullet: loaded from the URDF, base and arm placed kinematically."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pybullet_utils.bullet_client import BulletClient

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
        self._base = start
        self._arm = np.array(arm, float)
        self._arm_velocities = np.zeros(len(self.arm_indices))
        self._base_stale = self._arm_stale = True
        self.sync()

    # The loop moves the robot a hundred times a simulated second, but PyBullet is read far less
    # often (a contact query, a render, a link's pose): the poses are kept here and put into
    # PyBullet only when it is read (`sync`), which gives the same readings for less.
    def set_base(self, pose: Pose2D) -> None:
        """base_link at (x, y) on the ground plane's wheel height, turned by yaw."""
        if pose is not self._base:  # the drive keeps its pose object while it stands
            self._base = pose
            self._base_stale = True

    def set_arm(self, positions: Sequence[float], velocities: Sequence[float] | None = None
                ) -> None:
        self._arm = np.array(positions, float)
        self._arm_velocities = (np.zeros(len(self._arm)) if velocities is None
                                else np.array(velocities, float))
        self._arm_stale = True

    def sync(self) -> None:
        """Put PyBullet's robot where the simulation has it (before anything reads PyBullet):
        what moved only, the arm's joints in one call (a quarter of six calls' time)."""
        if self._base_stale:
            pose = self._base
            half = pose.yaw / 2
            self.client.resetBasePositionAndOrientation(
                self.body, [pose.x, pose.y, description.BASE_LINK_HEIGHT],
                [0.0, 0.0, math.sin(half), math.cos(half)])
            self._base_stale = False
        if self._arm_stale:
            self.client.resetJointStatesMultiDof(
                self.body, self.arm_indices, [[q] for q in self._arm.tolist()],
                [[dq] for dq in self._arm_velocities.tolist()])
            self._arm_stale = False

    @property
    def base(self) -> Pose2D:
        return self._base

    def arm_positions(self) -> np.ndarray:
        return self._arm.copy()

    def link_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World (position, quaternion xyzw) of a URDF link frame."""
        self.sync()
        index = self.links[name]
        if index == BASE_LINK:
            position, orientation = self.client.getBasePositionAndOrientation(self.body)
        else:
            state = self.client.getLinkState(self.body, index, computeForwardKinematics=True)
            position, orientation = state[4], state[5]
        return np.array(position), np.array(orientation)
