"""The Husky as a kinematic differential drive: limited speeds and accelerations, a command
watchdog, and wheel odometry integrated from noisy wheel speeds."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

import description
from schemas.geometry import Pose2D, Twist2D, wrap_angle

H = TypeVar("H")


@dataclass(frozen=True)
class DriveLimits:
    max_linear: float = description.MAX_LINEAR_SPEED
    max_linear_accel: float = description.MAX_LINEAR_ACCEL
    max_angular: float = description.MAX_ANGULAR_SPEED
    max_angular_accel: float = description.MAX_ANGULAR_ACCEL
    track: float = description.EFFECTIVE_TRACK


def _toward(current: float, target: float, max_step: float) -> float:
    return current + max(-max_step, min(max_step, target - current))


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


def integrate(pose: Pose2D, linear: float, angular: float, dt: float) -> Pose2D:
    """Exact motion along the arc driven at constant (v, w) for dt."""
    if abs(angular) < 1e-9:
        heading = pose.yaw
        return Pose2D(x=pose.x + linear * dt * math.cos(heading),
                      y=pose.y + linear * dt * math.sin(heading), yaw=pose.yaw)
    yaw = pose.yaw + angular * dt
    radius = linear / angular
    return Pose2D(x=pose.x + radius * (math.sin(yaw) - math.sin(pose.yaw)),
                  y=pose.y - radius * (math.cos(yaw) - math.cos(pose.yaw)),
                  yaw=wrap_angle(yaw))


class DiffDrive:
    """The true base motion. Commands are (v, w) stamped in sim time; a stale one means stop."""

    def __init__(self, pose: Pose2D, timeout_s: float, limits: DriveLimits = DriveLimits()) -> None:
        self.pose = pose
        self.limits = limits
        self.timeout_s = timeout_s
        self.linear = 0.0
        self.angular = 0.0
        self._command = (0.0, 0.0)
        self._command_time: float | None = None

    def command(self, linear: float, angular: float, sim_time: float) -> None:
        self._command = (linear, angular)
        self._command_time = sim_time

    def command_is_fresh(self, sim_time: float) -> bool:
        return (self._command_time is not None
                and sim_time - self._command_time <= self.timeout_s)

    def step(self, dt: float, sim_time: float,
             blocked: Callable[[Pose2D, Pose2D], H | None] | None = None) -> H | None:
        """Ramp (v, w) toward the command (or toward rest if it is stale), then move, unless
        `blocked(pose, next_pose)` names what the move runs into: then the base stops where it
        is (both speeds zero) and that is returned."""
        target_v, target_w = self._command if self.command_is_fresh(sim_time) else (0.0, 0.0)
        lim = self.limits
        self.linear = _toward(self.linear, _clamp(target_v, lim.max_linear),
                              lim.max_linear_accel * dt)
        self.angular = _toward(self.angular, _clamp(target_w, lim.max_angular),
                               lim.max_angular_accel * dt)
        if self.linear == 0.0 and self.angular == 0.0:
            return None
        pose = integrate(self.pose, self.linear, self.angular, dt)
        hit = blocked(self.pose, pose) if blocked is not None else None
        if hit is not None:
            self.linear = self.angular = 0.0
            return hit
        self.pose = pose
        return None

    @property
    def moving(self) -> bool:
        return self.linear != 0.0 or self.angular != 0.0

    @property
    def wheel_speeds(self) -> tuple[float, float]:
        """(left, right) rim speeds in m/s: v = (vr + vl) / 2, w = (vr - vl) / track."""
        half = self.angular * self.limits.track / 2
        return self.linear - half, self.linear + half

    @property
    def twist(self) -> Twist2D:
        return Twist2D(linear=self.linear, angular=self.angular)


class WheelOdometry:
    """Dead reckoning in `odom` from wheel speeds each perturbed by relative Gaussian noise."""

    def __init__(self, relative_noise: float, rng: np.random.Generator,
                 track: float = description.EFFECTIVE_TRACK,
                 wheel_bias: tuple[float, float] = (0.0, 0.0)) -> None:
        self.pose = Pose2D(x=0.0, y=0.0, yaw=0.0)
        self.twist = Twist2D(linear=0.0, angular=0.0)
        self._noise = relative_noise
        self._bias = 1.0 + np.asarray(wheel_bias, float)
        self._rng = rng
        self._track = track

    def step(self, wheel_left: float, wheel_right: float, dt: float) -> None:
        if wheel_left == 0.0 and wheel_right == 0.0:  # still wheels: noise of nothing is nothing
            if self.twist.linear or self.twist.angular:
                self.twist = Twist2D(linear=0.0, angular=0.0)
            return
        scale = self._bias + self._noise * self._rng.standard_normal(2)
        left, right = wheel_left * scale[0], wheel_right * scale[1]
        linear, angular = (right + left) / 2, (right - left) / self._track
        self.twist = Twist2D(linear=linear, angular=angular)
        self.pose = integrate(self.pose, linear, angular, dt)
