"""Which fruits and leaves the robot may be pressing into, without asking PyBullet of each.

Fruits and leaves are spheres that stop nothing (scene.py's SOFT group), but the judge counts
the robot's touches of them and a fruit the robot presses into is pushed off where it hangs
(simulator.py's `_press`). That is asked every step the robot moves, so the cheap tests come
first: no sphere is asked while the robot has not crossed the gap the last query left to every
sphere's bounds (clearance.py; a fruit's bounds are its rest sphere grown by how far the wind and
the robot's pushes can move it before it falls), and then PyBullet is asked only of the (sphere,
link) pairs whose bounds meet, one link at a time (a query against the whole robot costs
several times one against a link).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.geometry import Pose2D
from services.sim.clearance import ContactClearance, RobotReach

LOCAL_M = 1.0  # how far the base goes before the spheres near it are sorted out again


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

    def overlapping(self, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sphere, box) index pairs of the spheres that meet the AABBs ((k, 2, 3))."""
        if not len(self.bodies) or not len(boxes):
            return np.zeros(0, int), np.zeros(0, int)
        centres = self.centres[:, None, :]  # (n, 1, 3)
        outside = np.maximum(boxes[None, :, 0] - centres, 0.0) + np.maximum(
            centres - boxes[None, :, 1], 0.0)  # (n, k, 3): one side is 0
        near = np.linalg.norm(outside, axis=2) <= self.radii[:, None]
        spheres, links = np.nonzero(near)
        return spheres, links


class SoftTouch:
    """The leaves (fixed) and the fruits (where they are now, given each call) near the robot's
    links, each behind its own clearance: the fruits are asked every step the robot moves (a
    push must not wait), the leaves only when contacts are (they yield and are only counted).
    Both look only at the spheres within reach of where the base is (`local`): a tree or two of
    an orchard's hundreds of leaves."""

    def __init__(self, reach: RobotReach, leaves: Spheres, fruits_at_rest: Spheres,
                 fruit_reach_m: float, base: Pose2D, local_m: float = LOCAL_M) -> None:
        self._reach = reach
        self._all_leaves, self._all_fruits = leaves, fruits_at_rest
        self._fruit_reach_m, self._local_m = fruit_reach_m, local_m
        self._robot_m = float(reach.rho.max())  # no point of the robot is farther from its base
        self._made_at: np.ndarray | None = None
        self.local(base)

    def local(self, base: Pose2D) -> None:
        """Keep the leaves and fruit bodies that a link could touch while the base stays within
        `local_m` of `base`, and fresh clearances for them; once it has moved farther, again."""
        at = np.array([base.x, base.y])
        if self._made_at is not None and np.linalg.norm(at - self._made_at) <= self._local_m:
            return
        self._made_at = at
        self.leaves = self._near(self._all_leaves, at, 0.0)
        fruits = self._near(self._all_fruits, at, self._fruit_reach_m)
        self.fruit_bodies = set(fruits.bodies.tolist())
        self.leaf_clearance = ContactClearance(self._reach, self.leaves.bounds())
        self.fruit_clearance = ContactClearance(self._reach, fruits.bounds(self._fruit_reach_m))

    def _near(self, spheres: Spheres, at: np.ndarray, grown_m: float) -> Spheres:
        apart = np.linalg.norm(spheres.centres[:, :2] - at, axis=1)
        keep = apart <= self._robot_m + self._local_m + spheres.radii + grown_m
        return Spheres(spheres.bodies[keep], spheres.centres[keep], spheres.radii[keep])

    @staticmethod
    def pairs(spheres: Spheres, boxes: np.ndarray, links: list[int]) -> list[tuple[int, int]]:
        """(body, PyBullet link) of every sphere and link whose AABB it meets."""
        index, box = spheres.overlapping(boxes)
        return [(int(spheres.bodies[i]), links[k]) for i, k in zip(index, box, strict=True)]
