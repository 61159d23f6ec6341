"""Pure path following for a differential-drive base: pose in, velocity command out.

At each waypoint the base turns in place toward the next one, then drives straight to it, steering
toward a point a little ahead on the segment so it stays on the line, and braking on a profile it
can always follow so it stops on the waypoint. At the goal it turns in place to the goal yaw; if it
then stands outside the position tolerance it drives the short way back (forward or reverse) and
turns again, a bounded number of times. Every command respects the speed and acceleration caps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from itertools import pairwise

from schemas.geometry import Pose2D, Twist2D, wrap_angle
from services.navigation.config import FollowerConfig

_AT_REST_M_S = 0.005
_AT_REST_RAD_S = 0.01
_SETTLE_S = 0.5


class Phase(StrEnum):
    ROTATING = "rotating"
    DRIVING = "driving"
    ALIGNING = "aligning"
    DONE = "done"


@dataclass(frozen=True)
class Tolerances:
    position_m: float
    yaw_rad: float


@dataclass(frozen=True)
class Command:
    twist: Twist2D
    phase: Phase
    distance_remaining_m: float


@dataclass(frozen=True)
class _Segment:
    start: tuple[float, float]
    end: tuple[float, float]
    reverse: bool = False

    @property
    def length(self) -> float:
        return math.dist(self.start, self.end)

    @property
    def direction(self) -> tuple[float, float]:
        length = self.length
        return ((self.end[0] - self.start[0]) / length, (self.end[1] - self.start[1]) / length)


class PathFollower:
    def __init__(self, waypoints: Sequence[Pose2D], tolerances: Tolerances,
                 config: FollowerConfig, reversing: Sequence[bool] | None = None) -> None:
        """`reversing[i]`: drive the segment into waypoint i + 1 backwards (default: none)."""
        if len(waypoints) < 2:
            raise ValueError("a path needs a start and a goal")
        reversing = [False] * (len(waypoints) - 1) if reversing is None else reversing
        self.goal, self.tolerances, self.config = waypoints[-1], tolerances, config
        self._segments = [_Segment((a.x, a.y), (b.x, b.y), reverse) for (a, b), reverse in
                          zip(pairwise(waypoints), reversing, strict=True)
                          if math.hypot(b.x - a.x, b.y - a.y) > config.waypoint_tolerance_m]
        self._index = 0
        self._phase = Phase.ROTATING if self._segments else Phase.ALIGNING
        self._corrections = 0
        self._last = Twist2D(linear=0.0, angular=0.0)
        self._stopped_s = 0.0

    @property
    def phase(self) -> Phase:
        return self._phase

    def update(self, pose: Pose2D, velocity: Twist2D, dt: float) -> Command:
        """The command for the next `dt` seconds, given where the base is and how it moves."""
        target = self._target(pose)
        twist = self._limit(target, dt)
        self._last = twist
        return Command(twist, self._reported_phase(twist, velocity, dt), self._remaining(pose))

    def _reported_phase(self, twist: Twist2D, velocity: Twist2D, dt: float) -> Phase:
        """Done only once the base is at rest, so the final pose is the one that stays; a base
        whose measured velocity jitters counts as at rest after a while of zero commands."""
        commanded = twist.linear != 0.0 or twist.angular != 0.0
        self._stopped_s = 0.0 if commanded else self._stopped_s + dt
        if self._phase is not Phase.DONE:
            return self._phase
        moving = abs(velocity.linear) > _AT_REST_M_S or abs(velocity.angular) > _AT_REST_RAD_S
        settled = not moving or self._stopped_s >= _SETTLE_S
        return Phase.DONE if not commanded and settled else Phase.ALIGNING

    def _target(self, pose: Pose2D) -> Twist2D:
        """The wanted twist in the current phase; a phase that is over hands on to the next."""
        step = {Phase.ROTATING: self._rotating, Phase.DRIVING: self._driving,
                Phase.ALIGNING: self._aligning, Phase.DONE: self._holding}[self._phase]
        return step(pose)

    def _rotating(self, pose: Pose2D) -> Twist2D:
        error = wrap_angle(self._drive_heading(pose) - pose.yaw)
        if abs(error) > self.config.turn_tolerance_rad:
            return self._turn(error)
        self._phase = Phase.DRIVING
        return self._target(pose)

    def _driving(self, pose: Pose2D) -> Twist2D:
        twist = self._drive(pose)
        if twist is not None:
            return twist
        self._index += 1
        self._phase = Phase.ROTATING if self._index < len(self._segments) else Phase.ALIGNING
        return self._target(pose)

    def _aligning(self, pose: Pose2D) -> Twist2D:
        error = wrap_angle(self.goal.yaw - pose.yaw)
        if abs(error) > self.tolerances.yaw_rad / 2:
            return self._turn(error)
        self._finish_or_correct(pose)
        return self._target(pose)

    def _holding(self, pose: Pose2D) -> Twist2D:
        """Stopping at the goal; back to work if it coasted out of a tolerance meanwhile."""
        if abs(wrap_angle(self.goal.yaw - pose.yaw)) > self.tolerances.yaw_rad:
            self._phase = Phase.ALIGNING
            return self._target(pose)
        if self._offset(pose) > self.tolerances.position_m:
            self._finish_or_correct(pose)
            if self._phase is not Phase.DONE:
                return self._target(pose)
        return Twist2D(linear=0.0, angular=0.0)

    def _drive(self, pose: Pose2D) -> Twist2D | None:
        """Drive along the current segment; None once its end is reached."""
        segment = self._segments[self._index]
        dx, dy = segment.direction
        along = (segment.end[0] - pose.x) * dx + (segment.end[1] - pose.y) * dy
        if along <= self.config.waypoint_tolerance_m / 2:
            return None
        error = wrap_angle(self._steer_heading(pose, segment, along) - pose.yaw)
        if abs(error) > self.config.max_heading_error_rad:
            self._phase = Phase.ROTATING
            return self._turn(wrap_angle(self._drive_heading(pose) - pose.yaw))
        speed = self._braking_speed(along, self.config.max_linear_speed,
                                    self.config.max_linear_accel, self.config.min_linear_speed)
        speed *= max(0.0, math.cos(error))
        angular = _clip(self.config.heading_gain * error, self.config.max_angular_speed)
        return Twist2D(linear=-speed if segment.reverse else speed, angular=angular)

    def _steer_heading(self, pose: Pose2D, segment: _Segment, along: float) -> float:
        """Heading toward a point ahead on the segment; the segment's own close to its end."""
        dx, dy = segment.direction
        if along < self.config.lookahead_m / 2:
            heading = math.atan2(dy, dx)
        else:
            ahead = min(self.config.lookahead_m, along)
            # the pose projected onto the segment, then `ahead` further along it
            px = segment.end[0] - (along - ahead) * dx
            py = segment.end[1] - (along - ahead) * dy
            heading = math.atan2(py - pose.y, px - pose.x)
        return wrap_angle(heading + math.pi) if segment.reverse else heading

    def _drive_heading(self, pose: Pose2D) -> float:
        """The heading to face before driving the current segment: toward its end (or away)."""
        segment = self._segments[self._index]
        heading = math.atan2(segment.end[1] - pose.y, segment.end[0] - pose.x)
        return wrap_angle(heading + math.pi) if segment.reverse else heading

    def _turn(self, error: float) -> Twist2D:
        rate = self._braking_speed(abs(error), self.config.max_angular_speed,
                                   self.config.max_angular_accel, self.config.min_angular_speed)
        return Twist2D(linear=0.0, angular=math.copysign(rate, error))

    def _braking_speed(self, distance: float, cap: float, accel: float, creep: float) -> float:
        """A speed from which the base can still stop within `distance`, easing in at the end
        so that a command arriving a few steps late does not overshoot."""
        braking = math.sqrt(2 * accel * self.config.braking_share * distance)
        return max(creep, min(cap, braking, self.config.approach_gain * distance))

    def _finish_or_correct(self, pose: Pose2D) -> None:
        """Aligned: done if within tolerance, else a short straight drive back onto the goal."""
        if (self._offset(pose) <= self.tolerances.position_m
                or self._corrections >= self.config.max_corrections):
            self._phase = Phase.DONE
            return
        self._corrections += 1
        heading = math.atan2(self.goal.y - pose.y, self.goal.x - pose.x)
        reverse = abs(wrap_angle(heading - pose.yaw)) > math.pi / 2
        self._segments.append(_Segment((pose.x, pose.y), (self.goal.x, self.goal.y), reverse))
        self._index = len(self._segments) - 1
        self._phase = Phase.ROTATING

    def _offset(self, pose: Pose2D) -> float:
        return math.hypot(self.goal.x - pose.x, self.goal.y - pose.y)

    def _limit(self, target: Twist2D, dt: float) -> Twist2D:
        """Clip to the speed caps, then to what the acceleration caps allow within `dt`."""
        linear = _clip(target.linear, self.config.max_linear_speed)
        angular = _clip(target.angular, self.config.max_angular_speed)
        linear = self._last.linear + _clip(linear - self._last.linear,
                                           self.config.max_linear_accel * dt)
        angular = self._last.angular + _clip(angular - self._last.angular,
                                             self.config.max_angular_accel * dt)
        return Twist2D(linear=linear, angular=angular)

    def _remaining(self, pose: Pose2D) -> float:
        if self._phase in (Phase.ALIGNING, Phase.DONE):
            return self._offset(pose)
        segment = self._segments[self._index]
        ahead = sum(s.length for s in self._segments[self._index + 1:])
        return math.dist((pose.x, pose.y), segment.end) + ahead


def _clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))
