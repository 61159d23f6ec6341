"""Exact tests in the plane between the Husky's footprint, a rotated rectangle, and what the world
file holds: trunks (circles), obstacles (rotated boxes) and bounds (the footprint's corners).

Touching edges do not count as overlap. The world file's check (`schemas.world`) and the
simulator's bumper both test with these, so a world that passes `orchard world check` never
starts the robot in contact. Nothing here knows the world file: `schemas.world` imports this.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Circle:
    x: float
    y: float
    radius: float


@dataclass(frozen=True)
class Box:
    """A rectangle: centre, the cosine and sine of its yaw, half extents along its own x and y."""

    x: float
    y: float
    c: float
    s: float
    half_x: float
    half_y: float

    @classmethod
    def at(cls, x: float, y: float, yaw: float, half_x: float, half_y: float) -> Box:
        return cls(x, y, math.cos(yaw), math.sin(yaw), half_x, half_y)

    @property
    def radius(self) -> float:
        """The circumradius: nothing further from the centre than this plus its own reach meets
        the box."""
        return math.hypot(self.half_x, self.half_y)

    def corners(self) -> list[tuple[float, float]]:
        return [(self.x + self.c * u - self.s * v, self.y + self.s * u + self.c * v)
                for u in (-self.half_x, self.half_x) for v in (-self.half_y, self.half_y)]

    def meets(self, other: Circle | Box) -> bool:
        """Whether the two overlap; touching edges do not count."""
        dx, dy = other.x - self.x, other.y - self.y
        if math.hypot(dx, dy) >= self.radius + other.radius:
            return False
        if isinstance(other, Circle):
            return self._meets_circle(dx, dy, other.radius)
        return self._meets_box(dx, dy, other)

    def nearest(self, x: float, y: float) -> tuple[float, float]:
        """The point of the box nearest (x, y)."""
        dx, dy = x - self.x, y - self.y
        u = min(max(self.c * dx + self.s * dy, -self.half_x), self.half_x)
        v = min(max(-self.s * dx + self.c * dy, -self.half_y), self.half_y)
        return self.x + self.c * u - self.s * v, self.y + self.s * u + self.c * v

    def extent(self, ax: float, ay: float) -> float:
        """Half the box's extent along the unit axis (ax, ay)."""
        return (self.half_x * abs(self.c * ax + self.s * ay)
                + self.half_y * abs(-self.s * ax + self.c * ay))

    def _meets_circle(self, dx: float, dy: float, r: float) -> bool:
        u, v = self.c * dx + self.s * dy, -self.s * dx + self.c * dy
        gap_u, gap_v = max(abs(u) - self.half_x, 0.0), max(abs(v) - self.half_y, 0.0)
        return gap_u * gap_u + gap_v * gap_v < r * r

    def _meets_box(self, dx: float, dy: float, other: Box) -> bool:
        """The separating-axis test: the boxes overlap unless one of their four edge normals
        separates them."""
        for ax, ay in ((self.c, self.s), (-self.s, self.c), (other.c, other.s),
                       (-other.s, other.c)):
            if abs(dx * ax + dy * ay) >= self.extent(ax, ay) + other.extent(ax, ay):
                return False
        return True
