"""The occupancy grid of the orchard: built from the world file or the lidar, read by the planner.

Only `bounds`, `trees[].trunk` and `obstacles` of a world are read: fruits are ground truth that no
planner may use. Rows run along y and columns along x; the grid reaches a little beyond the bounds
so that the map edge itself is a band of occupied cells, and anything off the grid counts as
occupied too. A cell is occupied when any part of it overlaps a shape (exact square tests), so the
grid never under-reports an obstacle.
"""

from __future__ import annotations

import base64
import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

from schemas.geometry import Pose2D
from schemas.sim import LaserScan
from schemas.world import Bounds, Obstacle, World

FREE = -1
MAP_EDGE = "the map edge"
LIDAR_RETURN = "a lidar return"
_BORDER_CELLS = 2


@dataclass(frozen=True, eq=False)
class Grid:
    bounds: Bounds
    resolution: float
    origin_x: float  # the map position of cell (0, 0)'s lower-left corner
    origin_y: float
    labels: np.ndarray  # int32 (rows, cols): index into `names`, FREE where nothing is
    names: tuple[str, ...]

    @property
    def height(self) -> int:
        return self.labels.shape[0]

    @property
    def width(self) -> int:
        return self.labels.shape[1]

    @cached_property
    def occupied(self) -> np.ndarray:
        return self.labels != FREE

    @cached_property
    def clearance(self) -> np.ndarray:
        """Metres from each cell centre to the nearest occupied cell centre (0 where occupied)."""
        return ndimage.distance_transform_edt(~self.occupied, sampling=self.resolution)

    def cell_of(self, x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row and column of each point, and whether it lies on the grid."""
        col = np.floor((np.asarray(x) - self.origin_x) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y) - self.origin_y) / self.resolution).astype(np.int64)
        inside = (row >= 0) & (row < self.height) & (col >= 0) & (col < self.width)
        return row, col, inside

    def occupied_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        row, col, inside = self.cell_of(x, y)
        hit = np.ones(np.shape(inside), dtype=bool)
        hit[inside] = self.occupied[row[inside], col[inside]]
        return hit

    def clearance_at(self, x: float, y: float) -> float:
        row, col, inside = self.cell_of(x, y)
        return float(self.clearance[row, col]) if inside else 0.0

    def name_at(self, x: float, y: float) -> str:
        """What occupies the cell at (x, y), in words; off the grid is the map edge."""
        row, col, inside = self.cell_of(x, y)
        if not inside:
            return MAP_EDGE
        label = int(self.labels[row, col])
        return "free space" if label == FREE else self.names[label]

    def with_scan(self, scan: LaserScan, sensor: Pose2D) -> Grid:
        """A copy with every lidar return of `scan`, taken from `sensor` (the laser in map),
        marked occupied. Returns only add obstacles: a scan plane can miss what the world holds."""
        x, y = scan_points(scan, sensor)
        row, col, inside = self.cell_of(x, y)
        row, col = row[inside], col[inside]
        fresh = self.labels[row, col] == FREE
        if not fresh.any():
            return self
        names = self.names if LIDAR_RETURN in self.names else (*self.names, LIDAR_RETURN)
        labels = self.labels.copy()
        labels[row[fresh], col[fresh]] = names.index(LIDAR_RETURN)
        return replace(self, labels=labels, names=names)

    def occupancy_bytes(self) -> str:
        """Row-major cells, 0 free and 100 occupied, base64 (the OccupancyGrid message's data)."""
        cells = np.where(self.occupied, 100, 0).astype(np.uint8)
        return base64.b64encode(cells.tobytes()).decode()


def empty_grid(bounds: Bounds, resolution: float) -> Grid:
    """A grid over `bounds` where only the map edge is occupied."""
    border = _BORDER_CELLS * resolution
    width = math.ceil((bounds.x_max - bounds.x_min) / resolution) + 2 * _BORDER_CELLS
    height = math.ceil((bounds.y_max - bounds.y_min) / resolution) + 2 * _BORDER_CELLS
    grid = Grid(bounds=bounds, resolution=resolution, origin_x=bounds.x_min - border,
                origin_y=bounds.y_min - border, labels=np.full((height, width), FREE, np.int32),
                names=(MAP_EDGE,))
    xs, ys = _cell_centres(grid)
    outside = (xs < bounds.x_min) | (xs > bounds.x_max) | (ys < bounds.y_min) | (ys > bounds.y_max)
    return replace(grid, labels=np.where(outside, 0, FREE).astype(np.int32))


def grid_from_world(world: World, resolution: float) -> Grid:
    grid = empty_grid(world.bounds, resolution)
    labels, names = grid.labels.copy(), list(grid.names)
    xs, ys = _cell_centres(grid)
    half = resolution / 2

    def paint(name: str, cells: np.ndarray) -> None:
        names.append(name)
        labels[cells] = len(names) - 1

    for tree in world.trees:
        cx, cy = tree.trunk.position
        dx = np.maximum(np.abs(xs - cx) - half, 0.0)
        dy = np.maximum(np.abs(ys - cy) - half, 0.0)
        paint(f"{tree.id}'s trunk", dx * dx + dy * dy <= tree.trunk.radius ** 2)
    for obstacle in world.obstacles:
        paint(f"obstacle {obstacle.id}", _box_cells(xs, ys, obstacle, half))
    return replace(grid, labels=labels, names=tuple(names))


def grid_from_scan(bounds: Bounds, resolution: float, scan: LaserScan, sensor: Pose2D) -> Grid:
    """A grid of what one lidar scan saw, for when no world file describes the obstacles."""
    return empty_grid(bounds, resolution).with_scan(scan, sensor)


def scan_points(scan: LaserScan, sensor: Pose2D) -> tuple[np.ndarray, np.ndarray]:
    """Map positions of the scan's returns; beams that hit nothing (range_max + 1) are dropped."""
    ranges = np.asarray(scan.ranges, dtype=float)
    angles = scan.angle_min + scan.angle_increment * np.arange(ranges.size)
    hit = np.isfinite(ranges) & (ranges >= scan.range_min) & (ranges < scan.range_max)
    ranges, angles = ranges[hit], angles[hit] + sensor.yaw
    return sensor.x + ranges * np.cos(angles), sensor.y + ranges * np.sin(angles)


def _cell_centres(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    cols = grid.origin_x + (np.arange(grid.width) + 0.5) * grid.resolution
    rows = grid.origin_y + (np.arange(grid.height) + 0.5) * grid.resolution
    return np.meshgrid(cols, rows)


def _box_cells(xs: np.ndarray, ys: np.ndarray, box: Obstacle, half: float) -> np.ndarray:
    """Cells whose square overlaps the rotated box: the separating-axis test on all four axes."""
    c, s = abs(math.cos(box.yaw)), abs(math.sin(box.yaw))
    hx, hy = box.size[0] / 2, box.size[1] / 2
    dx, dy = xs - box.center[0], ys - box.center[1]
    u = dx * math.cos(box.yaw) + dy * math.sin(box.yaw)
    v = -dx * math.sin(box.yaw) + dy * math.cos(box.yaw)
    cell_reach = half * (c + s)
    return ((np.abs(u) <= hx + cell_reach) & (np.abs(v) <= hy + cell_reach)
            & (np.abs(dx) <= half + hx * c + hy * s) & (np.abs(dy) <= half + hx * s + hy * c))
