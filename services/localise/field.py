"""The likelihood field: metres from every point of the map to the nearest surveyed solid.

Built from the same occupancy grid navigation plans on (worldmap.grid), at a finer resolution,
without the map edge: the lidar sees trunks, posts and crates, never the survey's boundary.
Read with bilinear interpolation, so a pose a fraction of a cell off scores differently.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from schemas.world import World
from worldmap.grid import MAP_EDGE, Grid, grid_from_world


class LikelihoodField:
    def __init__(self, grid: Grid, max_distance_m: float) -> None:
        solid = grid.occupied & (grid.labels != grid.names.index(MAP_EDGE))
        if not solid.any():
            raise ValueError("the map holds nothing a lidar could see (no trunk, no obstacle)")
        self.max_distance_m = max_distance_m
        self._resolution = grid.resolution
        # cell centres: (origin + (index + 0.5) * resolution)
        self._x0 = grid.origin_x + grid.resolution / 2
        self._y0 = grid.origin_y + grid.resolution / 2
        distance = ndimage.distance_transform_edt(~solid, sampling=grid.resolution)
        self.distance = np.minimum(distance, max_distance_m)
        # d distance / d y and / d x, for scan-to-map registration's steps
        self._gradient = np.gradient(self.distance, grid.resolution)

    @classmethod
    def of_world(cls, world: World, resolution_m: float, max_distance_m: float) -> LikelihoodField:
        return cls(grid_from_world(world, resolution_m), max_distance_m)

    def at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The distance at each point (any shape); off the map, the cap."""
        return self._sample(self.distance, x, y, self.max_distance_m)

    def gradient_at(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The distance's slope (d/dx, d/dy) at each point; off the map, flat."""
        return (self._sample(self._gradient[1], x, y, 0.0),
                self._sample(self._gradient[0], x, y, 0.0))

    def _sample(self, values: np.ndarray, x: np.ndarray, y: np.ndarray,
                outside: float) -> np.ndarray:
        rows = (np.asarray(y) - self._y0) / self._resolution
        cols = (np.asarray(x) - self._x0) / self._resolution
        flat = np.vstack([rows.ravel(), cols.ravel()])
        sampled = ndimage.map_coordinates(values, flat, order=1, mode="constant", cval=outside,
                                          prefilter=False)
        return sampled.reshape(np.shape(rows))
