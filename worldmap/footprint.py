"""Is the Husky's footprint, rotated to a pose and padded by a margin, clear in the grid?

The distance transform answers most poses from one lookup at the centre (far from everything, or an
obstacle inside the inscribed circle); only poses in between test a lattice of points covering the
rotated rectangle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from worldmap.grid import Grid


@dataclass(frozen=True)
class Contact:
    """Where a footprint first meets an obstacle, and what the obstacle is."""

    x: float
    y: float
    what: str

    def describe(self) -> str:
        return f"{self.what} at ({self.x:.2f}, {self.y:.2f})"


class Footprint:
    def __init__(self, grid: Grid, length: float, width: float, margin: float) -> None:
        self.grid = grid
        self.half_length, self.half_width = length / 2 + margin, width / 2 + margin
        self.circumradius = math.hypot(self.half_length, self.half_width)
        self.inradius = min(self.half_length, self.half_width)
        self._body = _lattice(self.half_length, self.half_width, grid.resolution / 2)
        # a point may sit anywhere in its cell, and an occupied cell reaches half a cell further
        self._slack = grid.resolution * math.sqrt(2)

    def collides(self, x: float, y: float, yaw: float) -> bool:
        clearance = self.grid.clearance_at(x, y)
        if clearance - self._slack > self.circumradius:
            return False
        if clearance + self._slack < self.inradius:
            return True
        px, py = self._points(x, y, yaw)
        return bool(self.grid.occupied_at(px, py).any())

    def contact(self, x: float, y: float, yaw: float) -> Contact | None:
        """The occupied point of the footprint nearest its centre, or None when it is clear."""
        px, py = self._points(x, y, yaw)
        hits = np.flatnonzero(self.grid.occupied_at(px, py))
        if hits.size == 0:
            return None
        nearest = hits[np.argmin(np.hypot(px[hits] - x, py[hits] - y))]
        cx, cy = float(px[nearest]), float(py[nearest])
        return Contact(cx, cy, self.grid.name_at(cx, cy))

    def _points(self, x: float, y: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        c, s = math.cos(yaw), math.sin(yaw)
        bx, by = self._body
        return x + c * bx - s * by, y + s * bx + c * by


def _lattice(half_length: float, half_width: float,
             spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame points covering the rectangle, edges included, no further apart than `spacing`."""
    xs = np.linspace(-half_length, half_length, math.ceil(2 * half_length / spacing) + 1)
    ys = np.linspace(-half_width, half_width, math.ceil(2 * half_width / spacing) + 1)
    bx, by = np.meshgrid(xs, ys)
    return bx.ravel(), by.ravel()
