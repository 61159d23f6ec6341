"""What the Husky's footprint at a pose runs into: the world's trunks, obstacles (posts, crates) and
edges. The simulator refuses any base step into one of them and reports the contact.

The tests are exact in the plane (rectangle against circle, the separating-axis test against
rotated boxes, corners against the bounds), as the world file's own start check is, so a world that
passes `orchard world check` never starts the robot in contact. Each step tests only the shapes
near the base: the list is rebuilt once the base has moved `reach_m` from where it was made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from description import FOOTPRINT_LENGTH, FOOTPRINT_WIDTH
from schemas.geometry import Pose2D
from schemas.world import World
from worldmap.footprint import Contact
from worldmap.grid import MAP_EDGE


@dataclass(frozen=True)
class _Circle:
    what: str
    x: float
    y: float
    radius: float

    @property
    def reach(self) -> float:
        return self.radius


@dataclass(frozen=True)
class _Box:
    what: str
    x: float
    y: float
    c: float
    s: float
    half_x: float
    half_y: float

    @property
    def reach(self) -> float:
        return math.hypot(self.half_x, self.half_y)

    def extent(self, ax: float, ay: float) -> float:
        """Half the box's extent along the unit axis (ax, ay)."""
        return (self.half_x * abs(self.c * ax + self.s * ay)
                + self.half_y * abs(-self.s * ax + self.c * ay))


class Bumper:
    def __init__(self, world: World, length: float = FOOTPRINT_LENGTH,
                 width: float = FOOTPRINT_WIDTH, reach_m: float = 1.0) -> None:
        self.half_length, self.half_width = length / 2, width / 2
        self.bounds = world.bounds
        self._shapes: list[_Circle | _Box] = [
            _Circle(f"{t.id}'s trunk", t.trunk.position[0], t.trunk.position[1], t.trunk.radius)
            for t in world.trees]
        self._shapes += [_Box(f"obstacle {o.id}", o.center[0], o.center[1], math.cos(o.yaw),
                              math.sin(o.yaw), o.size[0] / 2, o.size[1] / 2)
                         for o in world.obstacles]
        self._reach = reach_m
        self._near: list[_Circle | _Box] = []
        self._near_at: tuple[float, float] | None = None

    def hits(self, pose: Pose2D, margin: float = 0.0) -> list[Contact]:
        """Everything the footprint at `pose`, grown by `margin`, overlaps or crosses (touching
        edges do not count)."""
        hx, hy = self.half_length + margin, self.half_width + margin
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        found = []
        edge = self._edge(pose, c, s, hx, hy)
        if edge is not None:
            found.append(edge)
        radius = math.hypot(hx, hy)
        for shape in self._nearby(pose, radius):
            dx, dy = shape.x - pose.x, shape.y - pose.y
            if math.hypot(dx, dy) >= radius + shape.reach:
                continue
            if isinstance(shape, _Circle):
                overlap = _meets_circle(dx, dy, c, s, hx, hy, shape.radius)
            else:
                overlap = _meets_box(dx, dy, c, s, hx, hy, shape)
            if overlap:
                found.append(_nearest_point(shape.what, pose, c, s, hx, hy, shape.x, shape.y))
        return found

    def blocked(self, before: Pose2D, after: Pose2D) -> Contact | None:
        """What a step from `before` to `after` runs into: something the footprint overlaps at
        `after` but did not at `before` (a base placed in contact may still drive out)."""
        hits = self.hits(after)
        if not hits:
            return None
        already = {h.what for h in self.hits(before)}
        return next((h for h in hits if h.what not in already), None)

    def touches(self, pose: Pose2D, what: str, margin: float) -> bool:
        return any(h.what == what for h in self.hits(pose, margin))

    def _nearby(self, pose: Pose2D, radius: float) -> list[_Circle | _Box]:
        at = self._near_at
        if at is None or math.hypot(pose.x - at[0], pose.y - at[1]) > self._reach:
            limit = radius + 2 * self._reach
            self._near = [s for s in self._shapes
                          if math.hypot(s.x - pose.x, s.y - pose.y) < limit + s.reach]
            self._near_at = (pose.x, pose.y)
        return self._near

    def _edge(self, pose: Pose2D, c: float, s: float, hx: float, hy: float) -> Contact | None:
        """The footprint corner furthest outside the bounds, clamped onto them; None inside."""
        b = self.bounds
        worst, point = 0.0, None
        for u in (-hx, hx):
            for v in (-hy, hy):
                x, y = pose.x + c * u - s * v, pose.y + s * u + c * v
                out = max(b.x_min - x, x - b.x_max, b.y_min - y, y - b.y_max)
                if out > worst:
                    worst, point = out, (x, y)
        if point is None:
            return None
        return Contact(what=MAP_EDGE, x=min(max(point[0], b.x_min), b.x_max),
                   y=min(max(point[1], b.y_min), b.y_max))


def _meets_circle(dx: float, dy: float, c: float, s: float, hx: float, hy: float,
                  r: float) -> bool:
    u, v = c * dx + s * dy, -s * dx + c * dy
    gap_u, gap_v = max(abs(u) - hx, 0.0), max(abs(v) - hy, 0.0)
    return gap_u * gap_u + gap_v * gap_v < r * r


def _meets_box(dx: float, dy: float, c: float, s: float, hx: float, hy: float,
               box: _Box) -> bool:
    """The separating-axis test between the footprint and `box`."""
    for ax, ay in ((c, s), (-s, c), (box.c, box.s), (-box.s, box.c)):
        footprint = hx * abs(c * ax + s * ay) + hy * abs(-s * ax + c * ay)
        if abs(dx * ax + dy * ay) >= footprint + box.extent(ax, ay):
            return False
    return True


def _nearest_point(what: str, pose: Pose2D, c: float, s: float, hx: float, hy: float,
                   x: float, y: float) -> Contact:
    """The point of the footprint nearest (x, y)."""
    dx, dy = x - pose.x, y - pose.y
    u = min(max(c * dx + s * dy, -hx), hx)
    v = min(max(-s * dx + c * dy, -hy), hy)
    return Contact(what=what, x=pose.x + c * u - s * v, y=pose.y + s * u + c * v)
