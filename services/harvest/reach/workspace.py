"""The voxel grid around the arm base and the poses sampled in each voxel (paper 3.4.1-3.4.2).

Grid: 33 x 33 x 18 voxels of 0.08 m (19,602, the paper's count), centred on the arm's vertical
axis in x and y (±1.32 m, well past the arm's ~1.0 m horizontal reach). Its 1.44 m of height
hang down from the arm's highest reach (the tcp with the arm straight up), so fruit high in the
canopy is on the map; the 0.27 m just above the ground, under the Husky's deck height, is what
is left out (the grid stops at the ground if the reach is lower). Other resolutions keep the
same extent. Poses: N points on a Fibonacci sphere of the voxel's
radius around its centre, the tool axis pointing from the point to the centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEFAULT_RESOLUTION = 0.08
DEFAULT_ORIENTATIONS = 50
HALF_WIDTH_M = 1.32  # 16.5 voxels of 0.08 m either side of the arm axis
HEIGHT_M = 1.44  # 18 layers of 0.08 m down from the arm's highest reach
GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


@dataclass(frozen=True)
class VoxelGrid:
    """A dense grid with O(1) lookup: voxel (i, j, k) has its centre at origin + (i, j, k) * res."""

    resolution: float
    shape: tuple[int, int, int]
    origin: tuple[float, float, float]  # centre of voxel (0, 0, 0), link0 frame

    @classmethod
    def around_arm(cls, resolution: float, ground_z: float, reach_top_z: float) -> VoxelGrid:
        """The grid for an arm whose tcp reaches `reach_top_z` at most, above `ground_z`."""
        if not resolution > 0:
            raise ValueError(f"resolution must be > 0, got {resolution}")
        half = max(0, round(HALF_WIDTH_M / resolution - 0.5))
        layers = max(1, round(HEIGHT_M / resolution))
        bottom = max(ground_z, reach_top_z - layers * resolution)
        return cls(resolution, (2 * half + 1, 2 * half + 1, layers),
                   (-half * resolution, -half * resolution, bottom + resolution / 2))

    @property
    def count(self) -> int:
        return int(np.prod(self.shape))

    def centers(self) -> np.ndarray:
        """(V, 3) voxel centres, x-major (flat index = (i * ny + j) * nz + k)."""
        axes = [o + self.resolution * np.arange(n) for o, n in zip(self.origin, self.shape,
                                                                   strict=True)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)

    def index_of(self, points: np.ndarray) -> np.ndarray:
        """(M,) flat voxel index of each (M, 3) point, -1 outside the grid."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        ijk = np.rint((points - np.asarray(self.origin)) / self.resolution).astype(np.int64)
        inside = np.all((ijk >= 0) & (ijk < np.asarray(self.shape)), axis=1)
        ny, nz = self.shape[1], self.shape[2]
        flat = (ijk[:, 0] * ny + ijk[:, 1]) * nz + ijk[:, 2]
        return np.where(inside, flat, -1)


def fibonacci_sphere(count: int) -> np.ndarray:
    """(count, 3) unit vectors spread evenly by the golden angle (no two at the poles)."""
    if count < 1:
        raise ValueError(f"need at least one orientation, got {count}")
    i = np.arange(count)
    z = 1.0 - (2.0 * i + 1.0) / count
    radius = np.sqrt(1.0 - z * z)
    longitude = i * GOLDEN_ANGLE
    return np.stack((radius * np.cos(longitude), radius * np.sin(longitude), z), axis=1)


def reference_rotations(approach: np.ndarray) -> np.ndarray:
    """(M, 3, 3) tool rotations with z = approach and the fixed roll: tool x points as far down
    as it can, which puts the hand camera (on link6's -x side) above the gripper. A vertical
    approach has no 'down' across it; there link0's x axis is used instead."""
    approach = np.atleast_2d(approach)
    down = np.broadcast_to([0.0, 0.0, -1.0], approach.shape)
    across = down - np.sum(down * approach, axis=1, keepdims=True) * approach
    norm = np.linalg.norm(across, axis=1)
    vertical = norm < 1e-6
    fallback = np.broadcast_to([1.0, 0.0, 0.0], approach.shape)
    across = np.where(vertical[:, None], fallback - np.sum(fallback * approach, axis=1,
                                                            keepdims=True) * approach, across)
    x = across / np.linalg.norm(across, axis=1, keepdims=True)
    y = np.cross(approach, x)
    return np.stack((x, y, approach), axis=2)


@dataclass(frozen=True)
class PoseTargets:
    """Every pose of the map: voxel v, orientation k."""

    grid: VoxelGrid
    centers: np.ndarray  # (V, 3)
    directions: np.ndarray  # (K, 3) sphere points (unit)
    positions: np.ndarray  # (V, K, 3) tcp targets on the voxel's sphere
    approach: np.ndarray  # (K, 3) tool axis of orientation k: from the sphere point to the centre

    @classmethod
    def build(cls, grid: VoxelGrid, orientations: int) -> PoseTargets:
        centers = grid.centers()
        directions = fibonacci_sphere(orientations)
        radius = grid.resolution / 2.0
        positions = centers[:, None, :] + radius * directions[None, :, :]
        return cls(grid, centers, directions, positions, -directions)
