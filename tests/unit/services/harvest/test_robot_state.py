"""The harvest's view of the robot: the base pose a goal starts from is one at least as new as
the state its stop was reached on."""

from __future__ import annotations

import threading
import time

from schemas.base import Header, Time
from schemas.geometry import Pose2D, Twist2D
from schemas.sim import BaseState
from services.harvest.robot_state import RobotState


def _state(sim_time: float, x: float) -> BaseState:
    return BaseState(header=Header(stamp=Time(sec=0, nsec=0), source="sim", sequence=0),
                     sim_time=sim_time, pose=Pose2D(x=x, y=0.0, yaw=0.0),
                     velocity=Twist2D(linear=0.0, angular=0.0))


def test_a_pose_from_before_the_stop_is_waited_past() -> None:
    robot = RobotState()
    robot.on_base(_state(4.0, x=0.7))  # from the last metres
    threading.Timer(0.2, robot.on_base, (_state(5.0, x=1.0),)).start()
    began = time.monotonic()
    pose, fresh = robot.base_after(5.0, timeout=5.0)
    assert fresh and pose is not None and pose.x == 1.0
    assert 0.15 <= time.monotonic() - began < 2.0
    assert robot.base_after(4.5, timeout=0.0) == (pose, True)  # new enough already: at once


def test_without_a_new_enough_state_the_latest_is_given_and_said_to_be_stale() -> None:
    robot = RobotState()
    robot.on_base(_state(4.0, x=0.7))
    pose, fresh = robot.base_after(5.0, timeout=0.1)
    assert not fresh and pose is not None and pose.x == 0.7
