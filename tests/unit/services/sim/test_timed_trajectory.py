"""Timed arm goals: followed at their times without stopping, refused when too fast (the
simulator playing one: tests/integration/services/sim/test_timed_trajectory.py)."""

from __future__ import annotations

import itertools

import numpy as np
import pydantic
import pytest

import description
from schemas.sim import ArmTrajectoryGoal, TrajectoryPoint
from services.sim.trajectory import (
    TimedTrajectory,
    Trajectory,
    build_trajectory,
    timing_violation,
)

VMAX = np.array(description.arm_max_velocities())
AMAX = 4.0
START = np.array([0.1, -0.2, -1.5, 0.0, -1.0, 0.3])
TIMES = np.linspace(0.05, 2.0, 40)


def _wave(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A smooth motion from START, at rest at t = 0: positions and velocities (len(t), 6)."""
    amplitude = np.array([0.6, 0.3, -0.4, 0.5, 0.2, -0.8])
    phase = 1 - np.cos(np.pi * np.asarray(t)[:, None] / 2.0)
    speed = np.pi / 2.0 * np.sin(np.pi * np.asarray(t)[:, None] / 2.0)
    return START + amplitude * phase, amplitude * speed


def _points(with_velocities: bool = True) -> list[TrajectoryPoint]:
    q, v = _wave(TIMES)
    return [TrajectoryPoint(positions=p.tolist(), time_from_start_s=float(t),
                            velocities=dq.tolist() if with_velocities else None)
            for t, p, dq in zip(TIMES, q, v, strict=True)]


def test_timed_points_are_passed_at_their_times_with_their_velocities() -> None:
    trajectory = build_trajectory(START, _points(), VMAX, AMAX)
    assert isinstance(trajectory, TimedTrajectory)
    assert trajectory.duration == pytest.approx(TIMES[-1])
    q, v = _wave(TIMES)
    for t, position, velocity in zip(TIMES, q, v, strict=True):
        sampled = trajectory.sample(float(t))
        np.testing.assert_allclose(sampled[0], position, atol=1e-6)
        np.testing.assert_allclose(sampled[1], velocity, atol=1e-6)
    np.testing.assert_allclose(trajectory.sample(0.0)[0], START, atol=1e-12)
    np.testing.assert_allclose(trajectory.sample(0.0)[1], 0.0, atol=1e-12)


@pytest.mark.parametrize("with_velocities", [True, False])
def test_velocities_are_continuous_and_no_point_is_a_stop(with_velocities: bool) -> None:
    trajectory = build_trajectory(START, _points(with_velocities), VMAX, AMAX)
    for t in TIMES[:-1]:
        before, after = trajectory.sample(t - 1e-9), trajectory.sample(t + 1e-9)
        np.testing.assert_allclose(before[0], after[0], atol=1e-7)
        np.testing.assert_allclose(before[1], after[1], atol=1e-6)
    inner = [trajectory.sample(float(t))[1] for t in TIMES[5:-5]]
    assert min(np.linalg.norm(v) for v in inner) > 0.1
    if not with_velocities:
        np.testing.assert_allclose(trajectory.sample(trajectory.duration)[1], 0.0, atol=1e-12)


def test_untimed_points_keep_the_rest_to_rest_timing() -> None:
    waypoints = [[0.5, 0.0, -1.0, 0.2, 0.0, 0.0], [0.0, 0.3, -1.2, 0.0, 0.4, 1.0]]
    points = [TrajectoryPoint(positions=w) for w in waypoints]
    expected = Trajectory(np.vstack([START, waypoints]), VMAX, AMAX)
    for given in (points, waypoints):
        trajectory = build_trajectory(START, given, VMAX, AMAX)
        assert type(trajectory) is Trajectory
        assert trajectory.duration == pytest.approx(expected.duration)
        for t in np.linspace(0.0, expected.duration, 17):
            np.testing.assert_array_equal(trajectory.sample(t)[0], expected.sample(t)[0])


def test_a_goal_faster_than_a_joint_allows_is_refused_with_the_joint_named() -> None:
    def goal(speed_share: float, joint: int = 1) -> list[TrajectoryPoint]:
        end = START.copy()
        end[joint] += 0.5
        velocities = np.zeros(6)
        velocities[joint] = speed_share * VMAX[joint]
        return [TrajectoryPoint(positions=end.tolist(), velocities=velocities.tolist(),
                                time_from_start_s=1.0)]

    assert timing_violation(goal(1.04), VMAX, START) is None
    reason = timing_violation(goal(1.06), VMAX, START)
    assert reason is not None and "joint1" in reason and "5%" in reason
    with pytest.raises(ValueError, match="joint1"):
        build_trajectory(START, goal(1.06), VMAX, AMAX)
    # at rest at both ends, 1 rad in 0.5 s peaks at 3 rad/s between the points
    end = START + np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    too_quick = [TrajectoryPoint(positions=end.tolist(), velocities=[0.0] * 6,
                                 time_from_start_s=0.5)]
    assert "joint2 would move at 3.000" in (timing_violation(too_quick, VMAX, START) or "")
    assert timing_violation(too_quick, VMAX) is None  # the move from the arm is not judged
    assert timing_violation([TrajectoryPoint(positions=end.tolist())], VMAX, START) is None


def test_the_schema_takes_timed_or_untimed_goals_never_a_mix() -> None:
    q = [0.0] * 6
    ArmTrajectoryGoal.model_validate_json('{"points": [{"positions": [0, 0, 0, 0, 0, 0]}]}')
    bad = [
        [TrajectoryPoint(positions=q, time_from_start_s=1.0), TrajectoryPoint(positions=q)],
        [TrajectoryPoint(positions=q, time_from_start_s=1.0),
         TrajectoryPoint(positions=q, time_from_start_s=1.0)],
    ]
    for points in bad:
        with pytest.raises(pydantic.ValidationError):
            ArmTrajectoryGoal(points=points)
    for point in ({"positions": q, "velocities": q}, {"positions": q, "time_from_start_s": 0.0},
                  {"positions": q, "time_from_start_s": 1.0, "velocities": [0.0] * 5}):
        with pytest.raises(pydantic.ValidationError):
            TrajectoryPoint.model_validate(point)


def _random_points(rng: np.random.Generator, n: int) -> list[TrajectoryPoint]:
    times = np.cumsum(rng.uniform(0.02, 0.3, n))
    positions = START + np.cumsum(rng.normal(0.0, 0.08, (n, 6)), axis=0)
    velocities = rng.normal(0.0, 0.6, (n, 6))
    return [TrajectoryPoint(positions=p.tolist(), velocities=v.tolist(), time_from_start_s=t)
            for p, v, t in zip(positions, velocities, times, strict=True)]


def test_a_goal_is_judged_by_the_fastest_the_played_cubics_move() -> None:
    rng = np.random.default_rng(7)
    for _ in range(10):
        points = _random_points(rng, int(rng.integers(2, 30)))
        trajectory = build_trajectory(START, points, 100 * VMAX, AMAX)  # played, not judged
        # the played velocity, sampled densely: its peak per joint, an independent measure
        knots = [0.0] + [p.time_from_start_s for p in points]
        dense = np.concatenate([np.linspace(a, b, 100) for a, b in itertools.pairwise(knots)])
        sampled = np.max(np.abs([trajectory.sample(float(t))[1] for t in dense]), axis=0)
        share = float(np.max(sampled / VMAX))
        # a limit the sampled peak passes is refused; one a little above the true peak is not
        assert timing_violation(points, sampled / share * (share - 1e-6), START, 0.0)
        assert timing_violation(points, sampled * 1.01, START, 0.0) is None


def test_the_first_point_too_fast_is_named() -> None:
    times = np.arange(1, 11) * 0.5
    positions, velocities = _wave(times / 10.0)  # slow: 0.2 of the wave's speed at most
    velocities = velocities / 10.0
    velocities[[3, 7], 4] = 2.0 * VMAX[4]  # joint4 too fast at the 4th and the 8th point
    points = [TrajectoryPoint(positions=p.tolist(), velocities=v.tolist(), time_from_start_s=t)
              for p, v, t in zip(positions, velocities, times, strict=True)]
    reason = timing_violation(points, VMAX, START)
    assert reason is not None and reason.startswith("point 3 ") and "joint4" in reason
