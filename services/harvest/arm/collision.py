"""Self-collision and collision with the Husky (and the ground), checked by Pinocchio with coal.

Pairs: every two arm bodies that are not neighbours in the chain, and every arm body from link2 on
against every body fixed to the Husky (its chassis, wheels, top plate, bin, lidar, the arm's own
mount link0) and the ground plane. link1 only spins about the mount axis above link0, so it is the
mount's neighbour and cannot reach the body. Every body is inflated by CLEARANCE_M so that two
bodies closer than twice that count as touching: verdicts at exact contact are numerically
fragile, and a real arm tracking a trajectory needs the room anyway. Batches of configurations go
to Pinocchio's parallel broad-phase collision check (coal in C++ threads).

The pairs are split in pools: those that joint5 cannot change (`arm_free`), those with a body on
link6, the hand and camera (`hand_free`), and the first with a cylinder around the whole hand in
place of the hand's pairs (`free_for_any_roll`). The cylinder's axis is joint5's, so turning
joint5 leaves it in place: if it touches nothing, no roll can make the hand collide, and most
configurations need one check whatever their roll.
"""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from description import BASE_LINK_HEIGHT, URDF_PATH
from services.harvest.arm.kinematics import arm_kinematics

GROUND = "ground_plane"
CLEARANCE_M = 0.0025  # per body: 5 mm between any two


class CollisionChecker:
    """Collision verdicts for batches of (N, 6) arm configurations."""

    def __init__(self, urdf_path: Path = URDF_PATH, threads: int | None = None) -> None:
        self.kinematics = arm_kinematics(Path(urdf_path))
        model = self.kinematics.model
        self.geometry = pin.buildGeomFromUrdf(model, str(urdf_path), pin.COLLISION)
        for item in self.geometry.geometryObjects:
            item.geometry = _inflated(item.geometry, CLEARANCE_M)
        self._add_ground()
        self._add_pairs()
        self.threads = threads or max(1, os.cpu_count() or 1)
        hand = {i for i, item in enumerate(self.geometry.geometryObjects)
                if item.parentJoint == model.njoints - 1}
        pairs = list(self.geometry.collisionPairs)
        arm_pairs = [p for p in pairs if not {p.first, p.second} & hand]
        self._arm_pool = self._pool(self.geometry.copy(), arm_pairs)
        self._hand_pool = self._pool(self.geometry.copy(), [p for p in pairs
                                                            if {p.first, p.second} & hand])
        self._any_roll_pool = self._bounded_hand_pool(hand, arm_pairs)

    def _bounded_hand_pool(self, hand: set[int], arm_pairs: list[pin.CollisionPair]):
        geometry = self.geometry.copy()
        objects = self.geometry.geometryObjects
        last = self.kinematics.model.njoints - 1
        radius, low, high = _bounding_cylinder([objects[i] for i in sorted(hand)])
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, (low + high) / 2.0]))
        bound = geometry.addGeometryObject(pin.GeometryObject(
            "hand_bound", last, objects[min(hand)].parentFrame, placement,
            coal.Cylinder(radius, high - low)))
        pairs = arm_pairs + [pin.CollisionPair(j, bound) for j, item in enumerate(objects)
                             if item.parentJoint <= last - 2]
        return self._pool(geometry, pairs)

    def _pool(self, geometry: pin.GeometryModel, pairs: list[pin.CollisionPair]):
        geometry.removeAllCollisionPairs()
        for pair in pairs:
            geometry.addCollisionPair(pair)
        return pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(
            self.kinematics.model, geometry, self.threads)

    def _add_ground(self) -> None:
        # base_link sits BASE_LINK_HEIGHT above the ground; the ground is z = -height in base_link.
        plane = coal.Halfspace(np.array([0.0, 0.0, 1.0]), -BASE_LINK_HEIGHT + CLEARANCE_M)
        ground = pin.GeometryObject(GROUND, 0, 0, pin.SE3.Identity(), plane)
        self.geometry.addGeometryObject(ground)

    def _add_pairs(self) -> None:
        objects = self.geometry.geometryObjects
        for i, a in enumerate(objects):
            for j in range(i + 1, len(objects)):
                b = objects[j]
                if abs(a.parentJoint - b.parentJoint) >= 2:
                    self.geometry.addCollisionPair(pin.CollisionPair(i, j))

    @property
    def pair_names(self) -> list[tuple[str, str]]:
        objects = self.geometry.geometryObjects
        return [(objects[p.first].name, objects[p.second].name)
                for p in self.geometry.collisionPairs]

    def collision_free(self, q: np.ndarray) -> np.ndarray:
        """(N,) bool: True where configuration q[n] touches nothing it must not."""
        q = np.atleast_2d(q)
        free = self.free_for_any_roll(q)
        unsure = np.flatnonzero(~free)
        arm = self.arm_free(q[unsure])
        free[unsure[arm]] = self.hand_free(q[unsure[arm]])
        return free

    def free_for_any_roll(self, q: np.ndarray) -> np.ndarray:
        """(N,) bool: True guarantees q is collision-free whatever joint5 is (False: maybe not)."""
        return self._free(self._any_roll_pool, q)

    def arm_free(self, q: np.ndarray) -> np.ndarray:
        """(N,) bool: no collision among the pairs that joint5 does not move."""
        return self._free(self._arm_pool, q)

    def hand_free(self, q: np.ndarray) -> np.ndarray:
        """(N,) bool: no collision of the hand and camera (link6) with anything."""
        return self._free(self._hand_pool, q)

    def _free(self, pool, q: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if len(q) == 0:
            return np.zeros(0, dtype=bool)
        hits = pin.computeCollisionsInParallel(self.threads, pool, np.asfortranarray(q.T),
                                               True, False)
        return ~np.asarray(hits, dtype=bool)

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[str, str]]:
        """The pairs in collision at one configuration (for messages and tests)."""
        model = self.kinematics.model
        data, geometry_data = model.createData(), self.geometry.createData()
        pin.computeCollisions(model, data, self.geometry, geometry_data, np.asarray(q, float),
                              False)
        names = self.pair_names
        return [names[k] for k, result in enumerate(geometry_data.collisionResults)
                if result.isCollision()]


def _bounding_cylinder(objects: list[pin.GeometryObject]) -> tuple[float, float, float]:
    """(radius, z_low, z_high) of a cylinder about the joint frame's z axis holding every box or
    cylinder of `objects` (corners of each shape's bounding box, in the joint frame)."""
    corners = []
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    for item in objects:
        shape = item.geometry
        if isinstance(shape, coal.Box):
            half = np.asarray(shape.halfSide)
        elif isinstance(shape, coal.Cylinder):
            half = np.array([shape.radius, shape.radius, shape.halfLength])
        else:
            raise ValueError(f"no bound for hand shape {type(shape).__name__}")
        corners.append((signs * half) @ item.placement.rotation.T + item.placement.translation)
    points = np.concatenate(corners)
    return float(np.max(np.hypot(points[:, 0], points[:, 1]))), points[:, 2].min(), \
        points[:, 2].max()


def _inflated(shape: coal.CollisionGeometry, margin: float) -> coal.CollisionGeometry:
    """The shape grown by `margin` on every side (the URDF's collision shapes are boxes and
    cylinders; any other shape is refused rather than checked without its margin)."""
    if isinstance(shape, coal.Box):
        return coal.Box(*(2.0 * (np.asarray(shape.halfSide) + margin)))
    if isinstance(shape, coal.Cylinder):
        return coal.Cylinder(shape.radius + margin, 2.0 * (shape.halfLength + margin))
    if isinstance(shape, coal.Sphere):
        return coal.Sphere(shape.radius + margin)
    raise ValueError(f"no inflation for collision shape {type(shape).__name__}")


@cache
def collision_checker(urdf_path: Path = URDF_PATH) -> CollisionChecker:
    """One checker per URDF and process."""
    return CollisionChecker(Path(urdf_path))


def ground_height_in_arm_base(urdf_path: Path = URDF_PATH) -> float:
    """The ground's z in link0: below the mount by the mount height plus base_link's height."""
    kinematics = arm_kinematics(Path(urdf_path))
    return -(kinematics.base_in_root.translation[2] + BASE_LINK_HEIGHT)
