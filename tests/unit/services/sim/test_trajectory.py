"""Timing arm waypoints under each joint's velocity limit and the acceleration limit."""

from __future__ import annotations

import numpy as np
import pytest

import description
from schemas.sim import ARM_JOINTS
from services.sim.trajectory import Profile, Trajectory, limit_violation

VMAX = np.array(description.arm_max_velocities())
AMAX = 4.0


def _sampled(trajectory: Trajectory, dt: float = 1e-3):
    times = np.arange(0.0, trajectory.duration + dt, dt)
    samples = [trajectory.sample(t) for t in times]
    return times, np.array([s[0] for s in samples]), np.array([s[1] for s in samples])


@pytest.mark.parametrize("waypoints", [
    [[0, 0, 0, 0, 0, 0], [1.0, -0.5, 2.0, 0.1, 0.0, -3.0]],  # long: trapezoids
    [[0, 0, 0, 0, 0, 0], [0.01, 0.0, -0.02, 0, 0, 0], [0.01, 0.3, -0.02, 0, 0, 0.2]],  # short
    [[0.2] * 6, [0.2] * 6, [0.5, 0.2, 0.2, 0.2, 0.2, 0.2]],  # a repeated waypoint
])
def test_limits_hold_and_waypoints_are_hit(waypoints) -> None:
    trajectory = Trajectory(np.array(waypoints, float), VMAX, AMAX)
    times, positions, velocities = _sampled(trajectory)
    assert np.all(np.abs(velocities) <= VMAX + 1e-9)
    accelerations = np.diff(velocities, axis=0) / np.diff(times)[:, None]
    assert np.all(np.abs(accelerations) <= AMAX + 1e-6)
    np.testing.assert_allclose(positions[0], waypoints[0], atol=1e-12)
    np.testing.assert_allclose(trajectory.sample(trajectory.duration)[0], waypoints[-1],
                               atol=1e-12)
    elapsed = 0.0
    for segment, target in zip(trajectory.segments, waypoints[1:], strict=True):
        elapsed += segment.duration
        np.testing.assert_allclose(trajectory.sample(elapsed)[0], target, atol=1e-9)
        np.testing.assert_allclose(trajectory.sample(elapsed)[1], 0.0, atol=1e-9)


def test_joints_move_in_step_and_the_slowest_sets_the_pace() -> None:
    trajectory = Trajectory(np.array([[0.0] * 6, [3.0, 1.0, 0, 0, 0, 0]]), VMAX, AMAX)
    _, positions, velocities = _sampled(trajectory)
    # joint1 covers a third of joint0's distance at every instant: one straight line
    np.testing.assert_allclose(positions[:, 1], positions[:, 0] / 3, atol=1e-9)
    assert np.max(np.abs(velocities[:, 0])) == pytest.approx(VMAX[0])
    best = Profile.fastest(VMAX[0] / 3.0, AMAX / 3.0).duration  # joint0 alone
    assert trajectory.duration == pytest.approx(best)


def test_triangle_when_the_speed_limit_is_never_reached() -> None:
    profile = Profile.fastest(max_speed=10.0, max_accel=4.0)
    assert profile.cruise_s == 0.0
    assert profile.duration == pytest.approx(2 * np.sqrt(1 / 4.0))
    assert profile.at(profile.duration) == (1.0, 0.0)


def test_limit_violation_names_the_joint_and_value() -> None:
    limits = description.arm_joint_limits()
    ok = [[0.0] * 6, [1.0, -1.0, 2.0, 0, 0, 3.7]]
    assert limit_violation(ok, ARM_JOINTS, limits) is None
    bad = [[0.0] * 6, [0.0, 0.0, 0.0, 0.0, 0.0, 3.8]]
    reason = limit_violation(bad, ARM_JOINTS, limits)
    assert reason is not None and "point 1" in reason and "joint5" in reason and "3.8" in reason
    assert "joint2" in (limit_violation([[0, 0, float("nan"), 0, 0, 0]], ARM_JOINTS, limits) or "")
