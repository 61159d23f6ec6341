"""What the Husky's footprint at a pose runs into: the world's trunks, obstacles (posts, crates) and
edges. The simulator refuses any base step into one of them and reports the contact.

The tests are exact in the plane (`schemas.shapes`, the world file's own start check's), so a
world that passes `orchard world check` never starts the robot in contact. Each step tests only
the shapes near the base: the list is rebuilt once the base has moved `reach_m` from where it was
made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from schemas.footprint import FOOTPRINT_LENGTH, FOOTPRINT_WIDTH
from schemas.geometry import Pose2D
from schemas.shapes import Box, Circle
from schemas.world import World
from worldmap.footprint import Contact
from worldmap.grid import MAP_EDGE


@dataclass(frozen=True)
class _Shape:
    what: str
    outline: Circle | Box


class Bumper:
    def __init__(self, world: World, length: float = FOOTPRINT_LENGTH,
                 width: float = FOOTPRINT_WIDTH, reach_m: float = 1.0) -> None:
        self.half_length, self.half_width = length / 2, width / 2
        self.bounds = world.bounds
        self._shapes = [_Shape(f"{t.id}'s trunk", t.trunk.outline()) for t in world.trees]
        self._shapes += [_Shape(f"obstacle {o.id}", o.outline()) for o in world.obstacles]
        self._reach = reach_m
        self._near: list[_Shape] = []
        self._near_at: tuple[float, float] | None = None

    def hits(self, pose: Pose2D, margin: float = 0.0) -> list[Contact]:
        """Everything the footprint at `pose`, grown by `margin`, overlaps or crosses (touching
        edges do not count)."""
        footprint = Box.at(pose.x, pose.y, pose.yaw, self.half_length + margin,
                           self.half_width + margin)
        found = []
        edge = self._edge(footprint)
        if edge is not None:
            found.append(edge)
        for shape in self._nearby(pose, footprint.radius):
            if footprint.meets(shape.outline):
                x, y = footprint.nearest(shape.outline.x, shape.outline.y)
                found.append(Contact(what=shape.what, x=x, y=y))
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

    def _nearby(self, pose: Pose2D, radius: float) -> list[_Shape]:
        at = self._near_at
        if at is None or math.hypot(pose.x - at[0], pose.y - at[1]) > self._reach:
            limit = radius + 2 * self._reach
            self._near = [s for s in self._shapes
                          if math.hypot(s.outline.x - pose.x, s.outline.y - pose.y)
                          < limit + s.outline.radius]
            self._near_at = (pose.x, pose.y)
        return self._near

    def _edge(self, footprint: Box) -> Contact | None:
        """The footprint corner furthest outside the bounds, clamped onto them; None inside."""
        b = self.bounds
        worst, point = 0.0, None
        for x, y in footprint.corners():
            out = max(b.x_min - x, x - b.x_max, b.y_min - y, y - b.y_max)
            if out > worst:
                worst, point = out, (x, y)
        if point is None:
            return None
        return Contact(what=MAP_EDGE, x=min(max(point[0], b.x_min), b.x_max),
                       y=min(max(point[1], b.y_min), b.y_max))
