"""Timing a joint-space path under the joints' velocity and acceleration limits (TOPP-RA).

The shortcut path is a polyline; a robot can follow its corners only by stopping at each. So the
polyline is resampled every `spacing` rad and a cubic spline drawn through the samples: it runs
on the polyline's segments and rounds each corner within about one spacing of it. That rounding
leaves the collision-checked straight lines, so the spline is checked again, and wherever it
collides the spacing halves (the spline hugs the polyline ever closer) until it is clear.
TOPP-RA (`toppra`) then finds the fastest timing along the spline within the limits, slowing for
the corners instead of stopping at them. TOPP-RA enforces its constraints at grid points only, so
the samples handed out are checked against the true limits and the whole trajectory is slowed
uniformly where they are exceeded (time scaled by k divides velocities by k, accelerations by
k^2). Where no spline is clear (a corner or an end in near contact), each straight segment is
timed on its own from rest to rest: slower, but exactly on the lines that were checked.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import toppra

from schemas.sim import TrajectoryPoint
from services.harvest.pick.scene import PlanningScene

SAMPLE_DT_S = 0.02
SPACING_RAD = 0.2
HALVINGS = 5
LIMIT_SHARE = 0.97  # TOPP-RA's limits, of the true ones: room for its between-grid overshoot
_CHECK_SUBSAMPLES = 4  # accelerations checked this many times per sample interval

logging.getLogger("toppra").setLevel(logging.WARNING)


class TimingError(Exception):
    """The path could not be timed: the message says why."""


@dataclass(frozen=True)
class TimedPath:
    """A trajectory sampled every SAMPLE_DT_S (and at its end), at rest at both ends."""

    times: np.ndarray  # (M,) s from the start, times[0] = 0
    positions: np.ndarray  # (M, 6) rad
    velocities: np.ndarray  # (M, 6) rad/s

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def goal_points(self) -> list[TrajectoryPoint]:
        """The points of an ArmTrajectoryGoal: the start (t = 0, where the arm already is) left
        out."""
        return [TrajectoryPoint(positions=p.tolist(), velocities=v.tolist(), time_from_start_s=t)
                for t, p, v in zip(self.times[1:].tolist(), self.positions[1:],
                                   self.velocities[1:], strict=True)]


def time_path(scene: PlanningScene, path: np.ndarray, max_velocities: np.ndarray,
              max_accel: float, check_step_rad: float,
              sample_dt: float = SAMPLE_DT_S) -> TimedPath:
    """The fastest timing of the collision-free polyline `path` (N, 6) that TOPP-RA finds along a
    collision-free spline close to it, sampled every sample_dt."""
    path = np.asarray(path, dtype=float)
    if np.allclose(path, path[0]):  # nowhere to go
        return TimedPath(np.zeros(1), path[:1].copy(), np.zeros((1, path.shape[1])))
    import toppra  # here: the harvest's start is the fleet's (node.PRELOAD)

    velocities = np.asarray(max_velocities)
    try:
        splines = [_clear_spline(scene, path, check_step_rad)]
    except TimingError as exc:
        logging.getLogger(__name__).info("%s: stopping at each of its %d corners", exc,
                                         len(path) - 2)
        splines = [toppra.SplineInterpolator([0.0, float(np.linalg.norm(b - a))], [a, b])
                   for a, b in itertools.pairwise(path) if not np.allclose(a, b)]
    timed = [_sampled(_toppra(spline, LIMIT_SHARE * velocities, LIMIT_SHARE * max_accel),
                      velocities, max_accel, sample_dt) for spline in splines]
    return _joined(timed)


def _joined(parts: list[TimedPath]) -> TimedPath:
    """One path through parts that each end at rest where the next starts."""
    times, positions, velocities = [parts[0].times], [parts[0].positions], [parts[0].velocities]
    for part in parts[1:]:
        times.append(part.times[1:] + times[-1][-1])
        positions.append(part.positions[1:])
        velocities.append(part.velocities[1:])
    return TimedPath(np.concatenate(times), np.vstack(positions), np.vstack(velocities))


def _clear_spline(scene: PlanningScene, path: np.ndarray,
                  check_step_rad: float) -> toppra.SplineInterpolator:
    spacing = SPACING_RAD
    for _ in range(HALVINGS + 1):
        spline = _spline(path, spacing)
        stations = np.linspace(0.0, spline.duration,
                               max(2, math.ceil(spline.duration / check_step_rad) + 1))
        if all(scene.valid(q) for q in spline(stations)):
            return spline
        spacing /= 2.0
    raise TimingError(f"no collision-free spline within {spacing * 2:.4f} rad of the path")


def _spline(path: np.ndarray, spacing: float) -> toppra.SplineInterpolator:
    """A cubic spline through the polyline resampled every `spacing` (chord length)."""
    import toppra

    points = [path[:1]]
    for a, b in itertools.pairwise(path):
        count = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing))
        points.append(a + np.outer(np.arange(1, count + 1) / count, b - a))
    samples = np.vstack(points)
    chord = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(samples, axis=0), axis=1))))
    return toppra.SplineInterpolator(chord, samples)


def _toppra(spline: toppra.SplineInterpolator, max_velocities: np.ndarray, max_accel: float):
    import toppra.algorithm
    import toppra.constraint

    velocity = toppra.constraint.JointVelocityConstraint(max_velocities)
    acceleration = toppra.constraint.JointAccelerationConstraint(
        np.full(len(max_velocities), max_accel))
    instance = toppra.algorithm.TOPPRA([velocity, acceleration], spline,
                                       parametrizer="ParametrizeConstAccel")
    trajectory = instance.compute_trajectory(0.0, 0.0)
    if trajectory is None:
        raise TimingError("TOPP-RA found no timing within the limits")
    return trajectory


def _sampled(trajectory, max_velocities: np.ndarray, max_accel: float,
             sample_dt: float) -> TimedPath:
    duration = float(trajectory.duration)
    times = np.append(np.arange(0.0, duration, sample_dt), duration)
    if len(times) > 2 and times[-1] - times[-2] < sample_dt / 2:
        times = np.delete(times, -2)  # no sliver of an interval at the end
    fine = np.linspace(0.0, duration, (len(times) - 1) * _CHECK_SUBSAMPLES + 1)
    speed = np.max(np.abs(trajectory(fine, 1)) / max_velocities)
    accel = np.max(np.abs(trajectory(fine, 2))) / max_accel
    stretch = max(1.0, float(speed), math.sqrt(float(accel)))
    positions, velocities = trajectory(times), trajectory(times, 1)
    velocities[[0, -1]] = 0.0
    return TimedPath(times * stretch, positions, velocities / stretch)
