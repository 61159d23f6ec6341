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
        self._base_changed = threading.Condition(self._lock)
        self._joints: np.ndarray | None = None
        self._base: Pose2D | None = None
        self._base_time = -1.0  # the sim time of the base state _base is from

    def on_joints(self, message: JointState) -> None:
        with self._lock:
            self._joints = np.array(message.position)

    def on_base(self, message: BaseState) -> None:
        with self._lock:
            self._base, self._base_time = message.pose, message.sim_time
            self._base_changed.notify_all()

    def joints(self) -> np.ndarray | None:
        """A copy: the caller may keep it while newer joints arrive."""
        with self._lock:
            return None if self._joints is None else self._joints.copy()

    def base(self) -> Pose2D | None:
        with self._lock:
            return self._base

    def base_after(self, sim_time: float, timeout: float) -> tuple[Pose2D | None, bool]:
        """The latest pose once it is from a state at least `sim_time` new (waiting up to
        `timeout` wall seconds), and whether it is."""
        with self._lock:
            fresh = self._base_changed.wait_for(lambda: self._base_time >= sim_time, timeout)
            return self._base, fresh
