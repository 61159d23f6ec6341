"""The kinematic differential drive: limits, the watchdog, and wheel odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

import description
from schemas.geometry import Pose2D
from services.sim.drive import DiffDrive, WheelOdometry

DT = 0.01


def _run(drive: DiffDrive, seconds: float, start: float = 0.0, command=None) -> list[tuple]:
    """Step for `seconds` of sim time, re-sending `command` every step if given."""
    trace, t = [], start
    for _ in range(round(seconds / DT)):
        if command is not None:
            drive.command(*command, t)
        drive.step(DT, t)
        t += DT
        trace.append((t, drive.linear, drive.angular))
    return trace


def test_speeds_are_capped() -> None:
    drive = DiffDrive(Pose2D(x=0, y=0, yaw=0), timeout_s=0.5)
    _run(drive, 2.0, command=(5.0, -9.0))
    assert drive.linear == pytest.approx(description.MAX_LINEAR_SPEED)
    assert drive.angular == pytest.approx(-description.MAX_ANGULAR_SPEED)


def test_accelerations_are_capped() -> None:
    drive = DiffDrive(Pose2D(x=0, y=0, yaw=0), timeout_s=0.5)
    trace = _run(drive, 1.0, command=(1.0, 2.0))
    v = np.array([s[1] for s in trace])
    w = np.array([s[2] for s in trace])
    assert np.max(np.abs(np.diff(v))) <= description.MAX_LINEAR_ACCEL * DT + 1e-12
    assert np.max(np.abs(np.diff(w))) <= description.MAX_ANGULAR_ACCEL * DT + 1e-12
    # full speed after v_max / a_max, not before
    assert trace[round(1.0 / 3.0 / DT) - 2][1] < 1.0 and trace[40][1] == pytest.approx(1.0)


def test_straight_line_distance() -> None:
    drive = DiffDrive(Pose2D(x=1, y=2, yaw=math.pi / 2), timeout_s=0.5)
    _run(drive, 2.0, command=(0.5, 0.0))
    ramp = 0.5 * 0.5 / description.MAX_LINEAR_ACCEL  # time lost while accelerating
    assert drive.pose.x == pytest.approx(1.0, abs=1e-9)
    assert drive.pose.y == pytest.approx(2.0 + 0.5 * (2.0 - ramp), abs=5e-3)


def test_wheel_speeds_match_the_twist() -> None:
    drive = DiffDrive(Pose2D(x=0, y=0, yaw=0), timeout_s=0.5)
    _run(drive, 1.0, command=(0.4, 1.0))
    left, right = drive.wheel_speeds
    assert (right + left) / 2 == pytest.approx(drive.linear)
    assert (right - left) / description.EFFECTIVE_TRACK == pytest.approx(drive.angular)


def test_stale_command_ramps_to_a_stop() -> None:
    drive = DiffDrive(Pose2D(x=0, y=0, yaw=0), timeout_s=0.5)
    _run(drive, 1.0, command=(1.0, 1.0))
    last_command = 1.0 - DT
    trace = _run(drive, 1.5, start=1.0)  # no more commands
    first_slower = next(s for s in trace if s[1] < 1.0)
    assert last_command + 0.5 <= first_slower[0] <= last_command + 0.5 + 3 * DT
    assert first_slower[1] == pytest.approx(1.0 - description.MAX_LINEAR_ACCEL * DT)
    assert drive.linear == 0.0 and drive.angular == 0.0


def test_noise_free_odometry_follows_the_truth_from_its_origin() -> None:
    start = Pose2D(x=3, y=-1, yaw=0.5)
    drive = DiffDrive(start, timeout_s=0.5)
    odom = WheelOdometry(0.0, np.random.default_rng(0))
    t = 0.0
    for _ in range(300):
        drive.command(0.8, 0.6, t)
        drive.step(DT, t)
        odom.step(*drive.wheel_speeds, DT)
        t += DT
    dx, dy = drive.pose.x - start.x, drive.pose.y - start.y
    c, s = math.cos(start.yaw), math.sin(start.yaw)
    assert odom.pose.x == pytest.approx(c * dx + s * dy, abs=1e-9)
    assert odom.pose.y == pytest.approx(-s * dx + c * dy, abs=1e-9)
    assert odom.pose.yaw == pytest.approx(drive.pose.yaw - start.yaw, abs=1e-9)


def test_noisy_odometry_drifts_reproducibly() -> None:
    def run(seed: int) -> Pose2D:
        odom = WheelOdometry(0.05, np.random.default_rng(seed))
        for _ in range(500):
            odom.step(1.0, 1.0, DT)
        return odom.pose

    a, b, c = run(1), run(1), run(2)
    assert a == b and a != c
    assert a.x == pytest.approx(5.0, rel=0.05) and abs(a.y) > 1e-6
