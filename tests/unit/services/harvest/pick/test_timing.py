"""TOPP-RA timing: within the joint limits by finite differences, no stop at corners."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import description
from description import ARM_MAX_ACCEL
from schemas.sim import ArmTrajectoryGoal
from services.harvest.pick.scene import PlanningScene
from services.harvest.pick.timing import SAMPLE_DT_S, time_path
from services.sim.trajectory import Trajectory, timing_violation

VMAX = np.array(description.arm_max_velocities())
CORNERED = np.array([[0.0, 0.0, -1.5, 0.0, -1.0, 0.0], [0.8, -0.3, -1.5, 0.2, -1.0, 0.5],
                     [0.8, -0.5, -1.0, 0.2, -0.6, 0.5], [-0.4, -0.5, -1.0, 0.0, -0.6, 1.5]])


@pytest.fixture(scope="module")
def timed():
    scene = PlanningScene()
    assert all(scene.motion_valid(a, b, 0.01) for a, b in itertools.pairwise(CORNERED))
    return time_path(scene, CORNERED, VMAX, ARM_MAX_ACCEL, 0.02)


def test_finite_differences_stay_within_the_limits(timed) -> None:
    t, q = timed.times, timed.positions
    dt = np.diff(t)
    assert np.all(dt > 0) and np.max(dt) <= SAMPLE_DT_S * 1.5
    velocity = np.diff(q, axis=0) / dt[:, None]
    assert np.all(np.abs(velocity) <= VMAX * 1.01)
    acceleration = np.diff(velocity, axis=0) / ((dt[1:] + dt[:-1]) / 2)[:, None]
    assert np.max(np.abs(acceleration)) <= ARM_MAX_ACCEL * 1.05
    assert np.max(np.abs(acceleration)) >= ARM_MAX_ACCEL * 0.8  # and makes use of them


def test_the_velocities_match_the_positions_and_the_ends_are_at_rest(timed) -> None:
    t, q, v = timed.times, timed.positions, timed.velocities
    central = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]
    np.testing.assert_allclose(v[1:-1], central, atol=0.02)
    np.testing.assert_allclose(q[[0, -1]], CORNERED[[0, -1]], atol=1e-9)
    assert not np.any(v[[0, -1]])


def test_corners_are_rounded_not_stopped_at(timed) -> None:
    for corner in CORNERED[1:-1]:
        nearest = np.argmin(np.linalg.norm(timed.positions - corner, axis=1))
        assert np.linalg.norm(timed.positions[nearest] - corner) < 0.05
        assert np.linalg.norm(timed.velocities[nearest]) > 0.2
    assert timed.duration < 0.97 * Trajectory(CORNERED, VMAX, ARM_MAX_ACCEL).duration
    # a shortcut path's gentle bends cost almost nothing, where rest to rest stops at each
    bends = np.array([[np.cos(a) - 1.0, np.sin(a), -1.5, 0.0, -1.0, 0.0]
                      for a in np.linspace(0.0, 1.2, 7)])
    smooth = time_path(PlanningScene(), bends, VMAX, ARM_MAX_ACCEL, 0.02)
    assert smooth.duration < 0.6 * Trajectory(bends, VMAX, ARM_MAX_ACCEL).duration


def test_goal_points_are_a_timed_goal_the_simulator_accepts(timed) -> None:
    goal = ArmTrajectoryGoal(points=timed.goal_points())
    assert len(goal.points) == len(timed.times) - 1
    assert goal.points[-1].time_from_start_s == pytest.approx(timed.duration)
    assert timing_violation(goal.points, VMAX, CORNERED[0]) is None


class OnlyThePolyline:
    """A scene where nothing off the checked straight lines is free: no spline can be clear."""

    def __init__(self, path: np.ndarray) -> None:
        self.path = path

    def valid(self, q: np.ndarray) -> bool:
        return any(_off_segment(q, a, b) < 1e-6 for a, b in itertools.pairwise(self.path))


def _off_segment(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    share = np.clip(np.dot(q - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.linalg.norm(q - (a + share * (b - a))))


def test_where_no_spline_is_clear_it_stops_at_each_corner_on_the_checked_lines() -> None:
    scene = OnlyThePolyline(CORNERED)
    timed = time_path(scene, CORNERED, VMAX, ARM_MAX_ACCEL, 0.02)  # type: ignore[arg-type]
    assert all(scene.valid(q) for q in timed.positions)
    for corner in CORNERED[1:-1]:
        at = np.flatnonzero(np.all(np.isclose(timed.positions, corner, atol=1e-9), axis=1))
        assert len(at) == 1 and not np.any(timed.velocities[at[0]])  # at rest there
    np.testing.assert_allclose(timed.positions[[0, -1]], CORNERED[[0, -1]], atol=1e-9)
    assert timing_violation(ArmTrajectoryGoal(points=timed.goal_points()).points, VMAX,
                            CORNERED[0]) is None
    assert np.all(np.diff(timed.times) > 0)
