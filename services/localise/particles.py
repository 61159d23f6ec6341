"""A particle filter over the base's pose in `map` (Monte Carlo localisation, as AMCL does it):
odometry moves every particle by the motion it reports, with noise in proportion; a scan weighs
each by how near its returns fall to surveyed solids (field.py); the cloud is resampled when
its weight sits on too few particles. Poses are rows (x, y, yaw), vectorised over particles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.localise.config import LiDARModel, MotionNoise
from services.localise.field import LikelihoodField


def wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose b in the frame of pose a (both (x, y, yaw))."""
    c, s = np.cos(a[2]), np.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, wrap(b[2] - a[2])])


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Poses b (rows) given in the frames of poses a (rows), in a's parent frame."""
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack([a[..., 0] + c * b[..., 0] - s * b[..., 1],
                     a[..., 1] + s * b[..., 0] + c * b[..., 1],
                     wrap(a[..., 2] + b[..., 2])], axis=-1)


@dataclass(frozen=True)
class Estimate:
    pose: np.ndarray  # (x, y, yaw)
    covariance: np.ndarray  # 3x3


class ParticleFilter:
    def __init__(self, field: LikelihoodField, lidar: LiDARModel, motion: MotionNoise,
                 rng: np.random.Generator) -> None:
        self._field, self._lidar, self._motion, self._rng = field, lidar, motion, rng
        self.poses = np.zeros((0, 3))
        self.weights = np.zeros(0)

    def initialise(self, pose: np.ndarray, sigma: np.ndarray, count: int) -> None:
        """`count` particles drawn about `pose` with standard deviations `sigma` (x, y, yaw)."""
        self.poses = np.asarray(pose, float) + self._rng.normal(size=(count, 3)) * sigma
        self.poses[:, 2] = wrap(self.poses[:, 2])
        self.weights = np.full(count, 1.0 / count)

    def predict(self, motion: np.ndarray) -> None:
        """Move every particle by `motion` (dx, dy, dyaw in the base's frame before it)."""
        distance, turn = float(np.hypot(motion[0], motion[1])), abs(float(motion[2]))
        if distance == 0.0 and turn == 0.0:
            return
        m = self._motion
        sigma = np.array([m.per_metre_m * distance, m.per_metre_m * distance,
                          m.per_radian_rad * turn + m.per_metre_rad * distance])
        noisy = motion + self._rng.normal(size=self.poses.shape) * sigma
        self.poses = compose(self.poses, noisy)

    def update(self, points: np.ndarray, mount: np.ndarray) -> None:
        """Weigh each particle by the returns `points` ((n, 2), in the laser's frame, which sits
        at `mount` in the base's frame)."""
        if len(points) == 0:
            return
        lasers = compose(self.poses, np.broadcast_to(mount, self.poses.shape))
        c, s = np.cos(lasers[:, 2:3]), np.sin(lasers[:, 2:3])
        x = lasers[:, 0:1] + c * points[:, 0] - s * points[:, 1]
        y = lasers[:, 1:2] + s * points[:, 0] + c * points[:, 1]
        d = self._field.at(x, y)
        lidar = self._lidar
        hit = (1 - lidar.random_share) * np.exp(-0.5 * (d / lidar.hit_sigma_m) ** 2)
        log_likelihood = np.log(hit + lidar.random_share).sum(axis=1)
        log_weights = np.log(np.maximum(self.weights, 1e-300)) + log_likelihood
        weights = np.exp(log_weights - log_weights.max())
        self.weights = weights / weights.sum()

    def shift(self, delta: np.ndarray) -> None:
        """Move the whole cloud by `delta` (x, y, yaw in map): onto a registration's pose."""
        self.poses = self.poses + delta
        self.poses[:, 2] = wrap(self.poses[:, 2])

    def effective_count(self) -> float:
        return float(1.0 / np.sum(self.weights ** 2))

    def resample(self, jitter: np.ndarray) -> None:
        """Low-variance resampling, then a little spread (`jitter`: x, y, yaw deviations)."""
        count = len(self.weights)
        steps = (self._rng.random() + np.arange(count)) / count
        chosen = np.minimum(np.searchsorted(np.cumsum(self.weights), steps), count - 1)
        self.poses = self.poses[chosen] + self._rng.normal(size=(count, 3)) * jitter
        self.poses[:, 2] = wrap(self.poses[:, 2])
        self.weights = np.full(count, 1.0 / count)

    def estimate(self) -> Estimate:
        """The weighted mean (yaw on the circle) and covariance of the cloud."""
        w = self.weights
        yaw = np.arctan2(w @ np.sin(self.poses[:, 2]), w @ np.cos(self.poses[:, 2]))
        mean = np.array([w @ self.poses[:, 0], w @ self.poses[:, 1], yaw])
        residuals = self.poses - mean
        residuals[:, 2] = wrap(residuals[:, 2])
        return Estimate(mean, (residuals * w[:, None]).T @ residuals)
