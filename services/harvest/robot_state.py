"""What the harvest knows of the robot right now: the arm's latest joints and the base's latest
pose estimate, written on Zenoh threads and read by the goal's and the planner's threads."""

from __future__ import annotations

import threading

import numpy as np

from schemas.geometry import Pose2D
from schemas.sim import BaseState, JointState


class RobotState:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._joints: np.ndarray | None = None
        self._base: Pose2D | None = None

    def on_joints(self, message: JointState) -> None:
        with self._lock:
            self._joints = np.array(message.position)

    def on_base(self, message: BaseState) -> None:
        with self._lock:
            self._base = message.pose

    def joints(self) -> np.ndarray | None:
        """A copy: the caller may keep it while newer joints arrive."""
        with self._lock:
            return None if self._joints is None else self._joints.copy()

    def base(self) -> Pose2D | None:
        with self._lock:
            return self._base
