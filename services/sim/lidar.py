"""The 2D lidar: a fan of rays in the laser frame's xy plane, cast with one PyBullet batch.

The rays ignore the robot's own links (as a laser filter would drop them): only the world's
collision groups are in the ray mask.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pybullet_utils.bullet_client import BulletClient
from scipy.spatial.transform import Rotation

from services.sim.config import LidarConfig
from services.sim.scene import SOFT, SOLID


@dataclass(frozen=True)
class Scan:
    angles: np.ndarray
    ranges: np.ndarray  # metres; range_max + 1 where nothing was hit

    @property
    def increment(self) -> float:
        return float(self.angles[1] - self.angles[0])


def beam_angles(config: LidarConfig) -> np.ndarray:
    return np.linspace(config.angle_min, config.angle_max, config.beams)


def cast(client: BulletClient, config: LidarConfig, position: np.ndarray,
         quaternion_xyzw: np.ndarray) -> Scan:
    angles = beam_angles(config)
    local = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    directions = Rotation.from_quat(quaternion_xyzw).apply(local)
    ends = position + directions * config.range_max
    starts = np.broadcast_to(position, ends.shape)
    hits = client.rayTestBatch(starts.tolist(), ends.tolist(), collisionFilterMask=SOLID | SOFT)
    fractions = np.array([h[2] if h[0] >= 0 else np.inf for h in hits])
    ranges = fractions * config.range_max
    ranges[~np.isfinite(ranges) | (ranges < config.range_min)] = config.range_max + 1.0
    return Scan(angles=angles, ranges=ranges)
