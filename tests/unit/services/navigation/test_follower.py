"""The path follower in a closed loop with a small kinematic differential-drive model."""

from __future__ import annotations

import math
from itertools import pairwise

import pytest

from schemas.geometry import Pose2D, Twist2D, wrap_angle
from services.navigation.config import FollowerConfig
from services.navigation.follower import Command, PathFollower, Phase, Tolerances

DT = 0.04  # the simulator's 25 Hz
CONFIG = FollowerConfig()
TIGHT = Tolerances(position_m=0.05, yaw_rad=math.radians(2.0))


def integrate(pose: Pose2D, twist: Twist2D, dt: float) -> Pose2D:
    """Exact unicycle motion over dt (an arc, or a line when not turning)."""
    v, w = twist.linear, twist.angular
    if abs(w) < 1e-9:
        return Pose2D(x=pose.x + v * dt * math.cos(pose.yaw),
                      y=pose.y + v * dt * math.sin(pose.yaw), yaw=pose.yaw)
    yaw = pose.yaw + w * dt
    return Pose2D(x=pose.x + v / w * (math.sin(yaw) - math.sin(pose.yaw)),
                  y=pose.y - v / w * (math.cos(yaw) - math.cos(pose.yaw)), yaw=wrap_angle(yaw))


def run(waypoints: list[Pose2D], tolerances: Tolerances = TIGHT, seconds: float = 60.0,
        slip: float = 0.0, lag_steps: int = 0) -> tuple[Pose2D, list[Command]]:
    """Follow the path to the end. `slip` adds sideways drift per radian turned; `lag_steps`
    delays each command, as a simulator behind the fabric does."""
    follower, pose, commands = PathFollower(waypoints, tolerances, CONFIG), waypoints[0], []
    pending = [Twist2D(linear=0.0, angular=0.0)] * lag_steps
    velocity = Twist2D(linear=0.0, angular=0.0)
    for _ in range(round(seconds / DT)):
        command = follower.update(pose, velocity, DT)
        commands.append(command)
        if command.phase is Phase.DONE:
            break
        pending.append(command.twist)
        velocity = pending.pop(0)
        pose = integrate(pose, velocity, DT)
        pose = Pose2D(x=pose.x, y=pose.y + slip * abs(velocity.angular) * DT, yaw=pose.yaw)
    return pose, commands


def assert_within_limits(commands: list[Command]) -> None:
    previous = Twist2D(linear=0.0, angular=0.0)
    for command in commands:
        twist = command.twist
        assert abs(twist.linear) <= CONFIG.max_linear_speed + 1e-9
        assert abs(twist.angular) <= CONFIG.max_angular_speed + 1e-9
        assert abs(twist.linear - previous.linear) <= CONFIG.max_linear_accel * DT + 1e-9
        assert abs(twist.angular - previous.angular) <= CONFIG.max_angular_accel * DT + 1e-9
        previous = twist


def errors(pose: Pose2D, goal: Pose2D) -> tuple[float, float]:
    return math.hypot(pose.x - goal.x, pose.y - goal.y), abs(wrap_angle(pose.yaw - goal.yaw))


@pytest.mark.parametrize("waypoints", [
    # stop to stop along the lane, facing the trees
    [Pose2D(x=0.0, y=-1.2, yaw=math.pi / 2), Pose2D(x=3.5, y=-1.25, yaw=math.pi / 2)],
    # around an obstacle: three segments with turns in place between them
    [Pose2D(x=0.0, y=-1.2, yaw=0.0), Pose2D(x=1.0, y=-2.2, yaw=0.0),
     Pose2D(x=3.0, y=-2.2, yaw=0.0), Pose2D(x=4.0, y=-1.2, yaw=math.pi / 2)],
    # backwards along the lane, ending facing away
    [Pose2D(x=5.0, y=-1.2, yaw=math.pi / 2), Pose2D(x=0.2, y=-1.0, yaw=-math.pi / 2)],
])
@pytest.mark.parametrize("lag_steps", [0, 3])
def test_reaches_goal_within_tolerance_and_limits(waypoints: list[Pose2D],
                                                  lag_steps: int) -> None:
    pose, commands = run(waypoints, lag_steps=lag_steps)
    assert commands[-1].phase is Phase.DONE
    position_error, yaw_error = errors(pose, waypoints[-1])
    assert position_error <= TIGHT.position_m
    assert yaw_error <= TIGHT.yaw_rad
    assert_within_limits(commands)
    assert commands[-1].twist == Twist2D(linear=0.0, angular=0.0)


def test_reports_phases_in_order_and_distance_shrinking() -> None:
    waypoints = [Pose2D(x=0.0, y=0.0, yaw=math.pi / 2), Pose2D(x=3.0, y=0.0, yaw=math.pi / 2)]
    _, commands = run(waypoints)
    phases = [c.phase for i, c in enumerate(commands) if i == 0 or commands[i - 1].phase != c.phase]
    assert phases == [Phase.ROTATING, Phase.DRIVING, Phase.ALIGNING, Phase.DONE]
    driving = [c.distance_remaining_m for c in commands if c.phase is Phase.DRIVING]
    assert driving[0] == pytest.approx(3.0, abs=0.02) and driving[-1] < 0.02
    assert all(b <= a + 1e-6 for a, b in pairwise(driving))


def test_corrects_drift_from_turning_in_place() -> None:
    waypoints = [Pose2D(x=0.0, y=0.0, yaw=0.0), Pose2D(x=2.0, y=0.0, yaw=math.pi)]
    pose, commands = run(waypoints, slip=0.02)
    phases = [c.phase for c in commands]
    assert Phase.DRIVING in phases[phases.index(Phase.ALIGNING):]  # it did drive back
    assert errors(pose, waypoints[-1])[0] <= TIGHT.position_m
    assert errors(pose, waypoints[-1])[1] <= TIGHT.yaw_rad
    assert_within_limits(commands)


def test_goal_at_the_start_only_turns() -> None:
    waypoints = [Pose2D(x=1.0, y=1.0, yaw=0.0), Pose2D(x=1.0, y=1.0, yaw=1.0)]
    pose, commands = run(waypoints)
    assert all(c.twist.linear == 0.0 for c in commands)
    assert errors(pose, waypoints[-1])[1] <= TIGHT.yaw_rad


def test_backs_up_a_reversing_segment_without_turning() -> None:
    waypoints = [Pose2D(x=0.0, y=-0.7, yaw=math.pi / 2), Pose2D(x=0.0, y=-1.4, yaw=math.pi / 2)]
    follower = PathFollower(waypoints, TIGHT, CONFIG, reversing=[True])
    pose, velocity = waypoints[0], Twist2D(linear=0.0, angular=0.0)
    for _ in range(500):
        command = follower.update(pose, velocity, DT)
        if command.phase is Phase.DONE:
            break
        assert command.twist.linear <= 0.0
        velocity = command.twist
        pose = integrate(pose, velocity, DT)
        assert abs(wrap_angle(pose.yaw - math.pi / 2)) < math.radians(10)
    assert command.phase is Phase.DONE
    assert errors(pose, waypoints[-1])[0] <= TIGHT.position_m


def test_done_despite_a_jittering_velocity_reading() -> None:
    waypoints = [Pose2D(x=0.0, y=0.0, yaw=0.0), Pose2D(x=1.0, y=0.0, yaw=0.0)]
    follower, pose = PathFollower(waypoints, TIGHT, CONFIG), waypoints[0]
    jitter = Twist2D(linear=0.02, angular=-0.03)
    for _ in range(1000):
        command = follower.update(pose, jitter, DT)
        if command.phase is Phase.DONE:
            break
        pose = integrate(pose, command.twist, DT)
    assert command.phase is Phase.DONE
    assert errors(pose, waypoints[-1])[0] <= TIGHT.position_m
