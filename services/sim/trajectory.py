"""Timing joint waypoints: each segment is a rest-to-rest move, synchronised across joints.

All joints of a segment follow one normalised trapezoidal profile s(t) from 0 to 1, so they start
and stop together on the straight line in joint space between the waypoints. The profile's speed
and acceleration are the largest that keep every joint within its own limits: for a joint that
moves d, |d| * s' <= v_max and |d| * s'' <= a_max.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np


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


class Trajectory:
    """Waypoints (first one: where the arm is now) timed under per-joint speed and accel limits."""

    def __init__(self, waypoints: np.ndarray, max_speeds: np.ndarray, max_accel: float) -> None:
        waypoints = np.asarray(waypoints, dtype=float)
        self.segments = [_segment(a, b, np.asarray(max_speeds, float), max_accel)
                         for a, b in itertools.pairwise(waypoints)]
        self.end = waypoints[-1].copy()
        self.duration = sum(s.duration for s in self.segments)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities) at time t from the start; past the end, the last waypoint."""
        for segment in self.segments:
            if t <= segment.duration and segment.profile is not None:
                s, ds = segment.profile.at(t)
                return segment.start + s * segment.delta, ds * segment.delta
            t -= segment.duration
        return self.end.copy(), np.zeros_like(self.end)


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
