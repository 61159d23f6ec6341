"""Timing joint waypoints: rest to rest through each, or at the times a timed goal gives.

Untimed, each segment is a rest-to-rest move, synchronised across joints: all joints of a segment
follow one normalised trapezoidal profile s(t) from 0 to 1, so they start and stop together on
the straight line in joint space between the waypoints. The profile's speed and acceleration are
the largest that keep every joint within its own limits: for a joint that moves d,
|d| * s' <= v_max and |d| * s'' <= a_max.

Timed (a planner's trajectory, sampled), the arm passes through every point at its time with its
velocity, without stopping: cubic Hermite interpolation between consecutive points, so positions
and velocities are continuous. The arm starts at rest where it is at t = 0. A timed goal is
refused when a joint would move faster than its velocity limit by more than VELOCITY_TOLERANCE
anywhere (given velocities, and the peaks of the interpolation between points).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from schemas.sim import ARM_JOINTS, TrajectoryPoint

VELOCITY_TOLERANCE = 0.05


@dataclass(frozen=True)
class Profile:
    """A trapezoid (or triangle, when cruise_s is 0) taking s from 0 to 1."""

    peak_speed: float
    accel: float
    accel_s: float
    cruise_s: float

    @classmethod
    def fastest(cls, max_speed: float, max_accel: float) -> Profile:
        accel_s = max_speed / max_accel
        if max_speed * accel_s >= 1.0:  # never reaches max_speed: a triangle
            accel_s = math.sqrt(1.0 / max_accel)
            return cls(peak_speed=max_accel * accel_s, accel=max_accel, accel_s=accel_s,
                       cruise_s=0.0)
        return cls(peak_speed=max_speed, accel=max_accel, accel_s=accel_s,
                   cruise_s=(1.0 - max_speed * accel_s) / max_speed)

    @property
    def duration(self) -> float:
        return 2 * self.accel_s + self.cruise_s

    def at(self, t: float) -> tuple[float, float]:
        """(s, ds/dt) at time t, clamped to the ends."""
        t = min(max(t, 0.0), self.duration)
        a, ta, v = self.accel, self.accel_s, self.peak_speed
        if t < ta:
            return 0.5 * a * t * t, a * t
        if t < ta + self.cruise_s:
            return 0.5 * a * ta * ta + v * (t - ta), v
        left = self.duration - t
        return 1.0 - 0.5 * a * left * left, a * left


@dataclass(frozen=True)
class Segment:
    start: np.ndarray
    delta: np.ndarray
    profile: Profile | None  # None: no joint moves

    @property
    def duration(self) -> float:
        return self.profile.duration if self.profile else 0.0

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities) t into the segment (a moving one)."""
        assert self.profile is not None
        s, ds = self.profile.at(t)
        return self.start + s * self.delta, ds * self.delta


@dataclass(frozen=True)
class HermiteSegment:
    """The cubic from (start, start_velocity) to (end, end_velocity) in `duration` s."""

    start: np.ndarray
    end: np.ndarray
    start_velocity: np.ndarray
    end_velocity: np.ndarray
    duration: float

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        h = self.duration
        s = min(max(t / h, 0.0), 1.0)
        position = ((2 * s**3 - 3 * s**2 + 1) * self.start + (s**3 - 2 * s**2 + s) * h
                    * self.start_velocity + (3 * s**2 - 2 * s**3) * self.end
                    + (s**3 - s**2) * h * self.end_velocity)
        a, b, c = self._velocity_coefficients()
        return position, a * s * s + b * s + c

    def _velocity_coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """a, b, c of the velocity a s^2 + b s + c (s = t / duration), per joint."""
        slope = (self.end - self.start) / self.duration
        m0, m1 = self.start_velocity, self.end_velocity
        return 3 * (m0 + m1) - 6 * slope, 6 * slope - 4 * m0 - 2 * m1, m0


class Trajectory:
    """Waypoints (first one: where the arm is now) timed under per-joint speed and accel limits."""

    def __init__(self, waypoints: np.ndarray, max_speeds: np.ndarray, max_accel: float) -> None:
        waypoints = np.asarray(waypoints, dtype=float)
        self.segments: list[Segment | HermiteSegment] = [
            _segment(a, b, np.asarray(max_speeds, float), max_accel)
            for a, b in itertools.pairwise(waypoints)]
        self.end = waypoints[-1].copy()
        self.duration = sum(s.duration for s in self.segments)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities) at time t from the start; past the end, the last waypoint."""
        for segment in self.segments:
            if t <= segment.duration and segment.duration > 0:
                return segment.at(t)
            t -= segment.duration
        return self.end.copy(), np.zeros_like(self.end)


class TimedTrajectory(Trajectory):
    """Through knots: positions (N, 6) at times (N,), from 0 and strictly increasing, with
    velocities (N, 6), the first the arm at rest where it is: cubic Hermite between knots."""

    def __init__(self, times: np.ndarray, positions: np.ndarray,
                 velocities: np.ndarray) -> None:
        self.hermite = [HermiteSegment(positions[i], positions[i + 1], velocities[i],
                                       velocities[i + 1], float(times[i + 1] - times[i]))
                        for i in range(len(times) - 1)]
        self.segments = list(self.hermite)
        self.end = positions[-1].copy()
        self.duration = float(times[-1])
        self._times = times

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities) at time t from the start; past the end, the last point."""
        if t > self.duration:
            return self.end.copy(), np.zeros_like(self.end)
        # bisection: a planner's trajectory has a point every few hundredths of a second
        i = min(max(int(np.searchsorted(self._times, t)) - 1, 0), len(self.hermite) - 1)
        return self.hermite[i].at(t - float(self._times[i]))


def build_trajectory(start: np.ndarray, points: Sequence[Sequence[float] | TrajectoryPoint],
                     max_speeds: np.ndarray, max_accel: float) -> Trajectory:
    """The trajectory from `start` through `points`: rest to rest through plain waypoints or
    untimed points, at their times through timed ones. ValueError (the reason) for timed points
    that outrun a joint's velocity limit."""
    if not points or not isinstance(points[0], TrajectoryPoint) \
            or points[0].time_from_start_s is None:
        positions = [p.positions if isinstance(p, TrajectoryPoint) else p for p in points]
        return Trajectory(np.vstack([start, np.asarray(positions, float)]), max_speeds,
                          max_accel)
    timed = [p for p in points if isinstance(p, TrajectoryPoint)]
    reason = timing_violation(timed, max_speeds, start)
    if reason is not None:
        raise ValueError(reason)
    return _timed(np.asarray(start, float), timed)


def timing_violation(points: Sequence[TrajectoryPoint], max_speeds: Sequence[float] | np.ndarray,
                     start: np.ndarray | None = None,
                     tolerance: float = VELOCITY_TOLERANCE) -> str | None:
    """Why these timed points cannot be played (a joint faster than its limit by more than
    `tolerance`), or None; None for untimed points. Without `start` (where the arm is), the move
    to the first point is not judged."""
    if not points or points[0].time_from_start_s is None:
        return None
    allowed = (1.0 + tolerance) * np.asarray(max_speeds, float)
    origin = np.zeros(6) if start is None else np.asarray(start, float)
    times, positions, velocities = _knots(origin, points)
    speed = np.maximum(_peak_speeds(times, positions, velocities), np.abs(velocities[1:]))
    joints = np.argmax(speed / allowed, axis=1)
    over = speed[np.arange(len(points)), joints] > allowed[joints]
    if start is None:
        over[0] = False
    if not over.any():
        return None
    i = int(np.argmax(over))
    joint, point = int(joints[i]), points[i]
    return (f"point {i} (t = {point.time_from_start_s:.3f} s): {ARM_JOINTS[joint]} would "
            f"move at {speed[i, joint]:.3f} rad/s, over its limit {max_speeds[joint]:.3f} "
            f"rad/s by more than {tolerance:.0%}")


def _knots(start: np.ndarray, points: Sequence[TrajectoryPoint]
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, positions and velocities of the arm at rest at `start` at t = 0 and of the points."""
    times = np.array([p.time_from_start_s for p in points], float)
    positions = np.array([p.positions for p in points], float)
    velocities = _velocities(start, times, positions, points)
    return (np.concatenate(([0.0], times)), np.vstack([start, positions]),
            np.vstack([np.zeros(positions.shape[1]), velocities]))


def _peak_speeds(times: np.ndarray, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """Each joint's largest |velocity| on each cubic between consecutive knots (one row a
    segment): at an end or at the vertex of the velocity's parabola in s = t / duration."""
    slope = np.diff(positions, axis=0) / np.diff(times)[:, None]
    m0, m1 = velocities[:-1], velocities[1:]
    a, b = 3 * (m0 + m1) - 6 * slope, 6 * slope - 4 * m0 - 2 * m1
    vertex = np.clip(-b / np.where(np.abs(a) > 1e-12, 2 * a, np.inf), 0.0, 1.0)
    at_vertex = a * vertex**2 + b * vertex + m0
    return np.max(np.abs([m0, a + b + m0, at_vertex]), axis=0)


def _timed(start: np.ndarray, points: Sequence[TrajectoryPoint]) -> TimedTrajectory:
    return TimedTrajectory(*_knots(start, points))


def _velocities(start: np.ndarray, times: np.ndarray, positions: np.ndarray,
                points: Sequence[TrajectoryPoint]) -> np.ndarray:
    """The points' velocities; where a point gives none, the mean of the slopes into and out of
    it (zero at the last point, where the arm stops)."""
    knots = np.vstack([start, positions])
    slopes = np.diff(knots, axis=0) / np.diff(np.concatenate(([0.0], times)))[:, None]
    estimated = np.vstack([(slopes[:-1] + slopes[1:]) / 2.0, np.zeros((1, knots.shape[1]))])
    return np.array([estimated[i] if p.velocities is None else p.velocities
                     for i, p in enumerate(points)], float)


def _segment(start: np.ndarray, end: np.ndarray, max_speeds: np.ndarray,
             max_accel: float) -> Segment:
    delta = end - start
    distance = np.abs(delta)
    if not np.any(distance > 1e-12):
        return Segment(start, delta, None)
    moving = distance > 1e-12
    speed = float(np.min(max_speeds[moving] / distance[moving]))
    accel = float(np.min(max_accel / distance[moving]))
    return Segment(start, delta, Profile.fastest(speed, accel))


def limit_violation(points: list[list[float]], names: tuple[str, ...],
                    limits: tuple[tuple[float, float], ...]) -> str | None:
    """Why these waypoints cannot be played (a joint outside its limits), or None."""
    for i, positions in enumerate(points):
        for name, value, (lower, upper) in zip(names, positions, limits, strict=True):
            if not lower <= value <= upper:  # also catches NaN
                return (f"point {i}: {name} = {value:.4f} rad is outside its limits "
                        f"[{lower:.4f}, {upper:.4f}]")
    return None
