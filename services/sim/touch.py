"""Which fruits and leaves the robot may be pressing into, without asking PyBullet of each.

Fruits and leaves are spheres that stop nothing (scene.py's SOFT group), but the judge counts
the robot's touches of them and a fruit the robot presses into is pushed off where it hangs
(simulator.py's `_press`). That is asked every step the robot moves, so the cheap tests come
first: no sphere is asked while the robot has not crossed the gap the last query left to every
sphere's bounds (clearance.py; a fruit's bounds are its rest sphere grown by how far the wind and
the robot's pushes can move it before it falls), and then only the spheres that overlap a link's
AABB.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.sim.clearance import ContactClearance, RobotReach


@dataclass(frozen=True)
class Spheres:
    """PyBullet bodies of spheres: (n,) ids, (n, 3) centres, (n,) radii."""

    bodies: np.ndarray
    centres: np.ndarray
    radii: np.ndarray

    @classmethod
    def of(cls, bodies, centres, radii) -> Spheres:
        return cls(np.asarray(bodies, int), np.asarray(centres, float).reshape(-1, 3),
                   np.asarray(radii, float))

    def bounds(self, grown_m: float = 0.0) -> np.ndarray:
        """(n, 2, 3) their AABBs, grown by `grown_m`."""
        reach = (self.radii + grown_m)[:, None]
        return np.stack([self.centres - reach, self.centres + reach], axis=1)

    def overlapping(self, boxes: np.ndarray) -> np.ndarray:
        """Indices of the spheres that meet any of the AABBs ((k, 2, 3))."""
        if not len(self.bodies) or not len(boxes):
            return np.zeros(0, int)
        centres = self.centres[:, None, :]  # (n, 1, 3)
        outside = np.maximum(boxes[None, :, 0] - centres, 0.0) + np.maximum(
            centres - boxes[None, :, 1], 0.0)  # (n, k, 3): one side is 0
        distance = np.linalg.norm(outside, axis=2).min(axis=1)
        return np.flatnonzero(distance <= self.radii)


class SoftTouch:
    """The leaves (fixed) and the fruits (where they are now, given each call) near the robot."""

    def __init__(self, reach: RobotReach, leaves: Spheres, fruits_at_rest: Spheres,
                 fruit_reach_m: float) -> None:
        self.leaves = leaves
        self.clearance = ContactClearance(reach, np.concatenate(
            [leaves.bounds(), fruits_at_rest.bounds(fruit_reach_m)]))

    def near(self, boxes: np.ndarray, fruits: Spheres) -> tuple[np.ndarray, np.ndarray]:
        """The bodies of the leaves and of `fruits` that overlap the links' AABBs (the robot at
        the pose `clearance.queried` was told of)."""
        return (self.leaves.bodies[self.leaves.overlapping(boxes)],
                fruits.bodies[fruits.overlapping(boxes)])
