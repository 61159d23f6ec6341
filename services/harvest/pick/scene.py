"""The arm's collision world for one pick: itself, the Husky, the ground, the trees' wood and
the world's obstacles.

The self, Husky and ground pairs are `arm.collision`'s (every body inflated by its clearance);
the trees' trunks and branches and the world's obstacles (trellis posts, crates) within the arm's
reach are added as static obstacles against every arm body. Trunks are cylinders standing on the
ground, branches capsules: round ends cover the simulator's flat-ended branch cylinders and close
the gap where a branch leaves the trunk. Posts and crates are boxes turned by their yaw, as the
simulator builds them. Foliage is soft (the arm pushes leaves aside) and left out. The fruits
perception reports are balls a little smaller than themselves: a fruit yields a centimetre
before it is knocked off its stem, so the arm may brush one but not sweep through it; the
fruit being picked is left out of its own pick's scene. The wood and boxes are grown by a
padding for the survey's and the localisation's error and for the arm's travel between two
checked states of a motion.

One configuration is checked at a time on the calling thread, stopping at the first hit: inside
a planner that costs a few hundredths of a millisecond, where the parallel batch check pays
milliseconds of thread start-up per call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from description import BASE_LINK_HEIGHT, URDF_PATH
from schemas.geometry import Pose2D
from schemas.world import Obstacle, Tree
from services.harvest.arm.collision import collision_checker

# Farther than anything on the arm gets from link0 (the tcp reaches 1.33 m, the hand and camera
# a little more): an obstacle beyond this plus its radius cannot be touched.
REACH_M = 1.6
OBSTACLE_PADDING_M = 0.02
# How far a fruit's ball is shrunk: what the arm may push a fruit (the simulator drops one
# pushed 2 cm), less the travel between two checked states
FRUIT_GIVE_M = 0.01


@dataclass(frozen=True)
class Rod:
    """A static obstacle in link0: a cylinder from start to end, with round ends if capped."""

    name: str
    start: np.ndarray
    end: np.ndarray
    radius: float
    capped: bool

    def distance_to(self, point: np.ndarray) -> float:
        """Distance from point to the rod's axis segment."""
        axis = self.end - self.start
        share = np.clip(np.dot(point - self.start, axis) / max(np.dot(axis, axis), 1e-12), 0, 1)
        return float(np.linalg.norm(point - (self.start + share * axis)))


@dataclass(frozen=True)
class Block:
    """A static obstacle in link0: a box at center with half extents `half`, turned by yaw about
    z."""

    name: str
    center: np.ndarray
    half: np.ndarray
    yaw: float


@dataclass(frozen=True)
class Ball:
    """A perceived fruit in link0: its centre and radius."""

    name: str
    center: np.ndarray
    radius: float


SceneObstacle = Rod | Block | Ball


def arm_base_to_map(points: np.ndarray, base: Pose2D) -> np.ndarray:
    """(N, 3) points in link0 of the arm on a base_link at `base` -> `map`."""
    mount = collision_checker().kinematics.base_in_root.translation
    in_base = np.asarray(points, float) + mount
    c, s = math.cos(base.yaw), math.sin(base.yaw)
    return np.stack((base.x + c * in_base[:, 0] - s * in_base[:, 1],
                     base.y + s * in_base[:, 0] + c * in_base[:, 1],
                     BASE_LINK_HEIGHT + in_base[:, 2]), axis=1)


def map_to_arm_base(points: np.ndarray, base: Pose2D) -> np.ndarray:
    """(N, 3) points in `map` -> link0 of the arm on a base_link at `base` (ground at z = 0)."""
    mount = collision_checker().kinematics.base_in_root.translation
    c, s = math.cos(base.yaw), math.sin(base.yaw)
    offset = np.asarray(points, float) - np.array([base.x, base.y, BASE_LINK_HEIGHT])
    in_base = np.stack((c * offset[:, 0] + s * offset[:, 1], -s * offset[:, 0] + c * offset[:, 1],
                        offset[:, 2]), axis=1)
    return in_base - mount


def world_obstacles(trees: Sequence[Tree], obstacles: Sequence[Obstacle], base: Pose2D,
                    reach_m: float = REACH_M) -> list[Rod | Block]:
    """The trunks and branches of `trees` and the boxes of `obstacles` (in `map`) that the arm at
    `base` could touch, in link0."""
    return [*_rods(trees, base, reach_m), *_blocks(obstacles, base, reach_m)]


def fruit_obstacles(fruit_ids: Sequence[str], points_map: np.ndarray, radii: Sequence[float],
                    base: Pose2D) -> dict[str, Ball]:
    """The perceived fruits (centres in `map`) as balls in link0 of the arm at `base`, by id."""
    local = map_to_arm_base(np.asarray(points_map, float).reshape(-1, 3), base)
    return {fruit: Ball(f"fruit/{fruit}", centre, float(radius))
            for fruit, centre, radius in zip(fruit_ids, local, radii, strict=True)}


def _rods(trees: Sequence[Tree], base: Pose2D, reach_m: float) -> list[Rod]:
    """The trunks and branches of `trees` within reach_m of link0."""
    shapes, ends = [], []  # (name, radius, capped) and the two ends in `map`, of every rod
    for tree in trees:
        trunk = tree.trunk
        shapes.append((f"{tree.id}/trunk", trunk.radius, False))
        ends += [(*trunk.position, 0.0), (*trunk.position, trunk.height)]
        for i, b in enumerate(tree.branches):
            shapes.append((f"{tree.id}/branch_{i}", b.radius, True))
            ends += [b.start, b.end]
    # All at once, as a base planner asks for the scenes of tens of poses per fruit: a rod
    # whose bounding sphere is out of reach is surely out, the others are measured exactly
    local = map_to_arm_base(np.array(ends, float).reshape(-1, 3), base)
    starts, stops = local[0::2], local[1::2]
    radii = np.array([radius for _, radius, _ in shapes])
    beyond = (np.linalg.norm((starts + stops) / 2, axis=1)
              - np.linalg.norm(stops - starts, axis=1) / 2 - radii)
    rods = [Rod(shapes[k][0], starts[k], stops[k], shapes[k][1], shapes[k][2])
            for k in np.flatnonzero(beyond <= reach_m + 1e-6)]
    return [r for r in rods if r.distance_to(np.zeros(3)) <= reach_m + r.radius]


def _blocks(obstacles: Sequence[Obstacle], base: Pose2D, reach_m: float) -> list[Block]:
    """The boxes of `obstacles` whose bounding sphere comes within reach_m of link0."""
    if not obstacles:
        return []
    centers = map_to_arm_base(np.array([o.center for o in obstacles], float), base)
    halves = np.array([o.size for o in obstacles], float) / 2
    beyond = np.linalg.norm(centers, axis=1) - np.linalg.norm(halves, axis=1)
    return [Block(o.id, center, half, o.yaw - base.yaw)
            for o, center, half, gap in zip(obstacles, centers, halves, beyond, strict=True)
            if gap <= reach_m + 1e-6]


class PlanningScene:
    """Validity of single arm configurations: joint limits, self, Husky, ground and obstacles."""

    def __init__(self, obstacles: Sequence[SceneObstacle] = (),
                 padding_m: float = OBSTACLE_PADDING_M, urdf_path: Path = URDF_PATH) -> None:
        checker = collision_checker(Path(urdf_path))
        self.kinematics = checker.kinematics
        self.obstacles = tuple(obstacles)
        self.geometry = checker.geometry.copy()
        arm = [i for i, item in enumerate(self.geometry.geometryObjects) if item.parentJoint >= 1]
        root_from_link0 = self.kinematics.base_in_root
        for obstacle in self.obstacles:
            index = self.geometry.addGeometryObject(
                _geometry(obstacle, padding_m, root_from_link0))
            for body in arm:
                self.geometry.addCollisionPair(pin.CollisionPair(body, index))
        self._data = self.kinematics.model.createData()
        self._geometry_data = self.geometry.createData()
        # The naive manager only prefilters the pairs by bounding box: with some 30 bodies it
        # checks a configuration several times faster than computeCollisions over all pairs,
        # and faster than the tree-based managers (measured: 0.02 vs 0.12 and 0.05 ms).
        self._manager = pin.BroadPhaseManager_NaiveCollisionManager(
            self.kinematics.model, self.geometry, self.geometry.createData())
        self.checks = 0  # configurations checked so far (for benchmarks)

    def valid(self, q: np.ndarray) -> bool:
        """Within the joint limits and touching nothing it must not."""
        self.checks += 1
        q = np.asarray(q, dtype=float)
        if not bool(self.kinematics.within_limits(q)):
            return False
        return not pin.computeCollisions(self.kinematics.model, self._data, self._manager, q,
                                         True)

    def motion_valid(self, a: np.ndarray, b: np.ndarray, step_rad: float) -> bool:
        """Every state on the straight joint-space line a -> b valid, checked at least every
        step_rad (Euclidean, rad), b included and a assumed checked."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        count = max(1, math.ceil(float(np.linalg.norm(b - a)) / step_rad))
        return all(self.valid(a + (b - a) * (i / count)) for i in _bisection_order(count))

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[str, str]]:
        """The pairs in collision at q (for messages and tests)."""
        pin.computeCollisions(self.kinematics.model, self._data, self.geometry,
                              self._geometry_data, np.asarray(q, float), False)
        objects = self.geometry.geometryObjects
        return [(objects[pair.first].name, objects[pair.second].name)
                for pair, result in zip(self.geometry.collisionPairs,
                                        self._geometry_data.collisionResults, strict=True)
                if result.isCollision()]


def _bisection_order(count: int) -> list[int]:
    """1..count, the end first and then midpoints of ever smaller intervals: a blocked line is
    usually found after a few checks instead of after half of them."""
    order, seen, intervals = [count], {0, count}, [(0, count)]
    while intervals:
        low, high = intervals.pop(0)
        middle = (low + high) // 2
        if middle not in seen:
            seen.add(middle)
            order.append(middle)
            intervals += [(low, middle), (middle, high)]
    return order


def _geometry(obstacle: SceneObstacle, padding_m: float,
              root_from_link0: pin.SE3) -> pin.GeometryObject:
    """The obstacle as a coal shape fixed to the root (base_link): wood and boxes grown by
    padding_m, a fruit shrunk by FRUIT_GIVE_M."""
    if isinstance(obstacle, Ball):
        ball = coal.Sphere(max(obstacle.radius - FRUIT_GIVE_M, 0.005))
        return pin.GeometryObject(obstacle.name, 0, 0, root_from_link0 * pin.SE3(
            np.eye(3), obstacle.center), ball)
    if isinstance(obstacle, Block):
        box = coal.Box(*(2.0 * (obstacle.half + padding_m)))
        turn = pin.rpy.rpyToMatrix(0.0, 0.0, obstacle.yaw)
        placement = root_from_link0 * pin.SE3(turn, obstacle.center)
        return pin.GeometryObject(obstacle.name, 0, 0, placement, box)
    rod = obstacle
    axis = rod.end - rod.start
    length = float(np.linalg.norm(axis))
    radius = rod.radius + padding_m
    shape = coal.Capsule(radius, length) if rod.capped else coal.Cylinder(
        radius, length + 2.0 * padding_m)
    placement = root_from_link0 * pin.SE3(_z_to(axis / max(length, 1e-12)),
                                          (rod.start + rod.end) / 2.0)
    return pin.GeometryObject(rod.name, 0, 0, placement, shape)


def _z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation taking z onto the unit vector `direction`."""
    z = np.array([0.0, 0.0, 1.0])
    cross, cosine = np.cross(z, direction), float(np.dot(z, direction))
    if np.linalg.norm(cross) < 1e-9:
        return np.eye(3) if cosine > 0 else np.diag([1.0, -1.0, -1.0])
    skew = np.array([[0, -cross[2], cross[1]], [cross[2], 0, -cross[0]],
                     [-cross[1], cross[0], 0]])
    return np.eye(3) + skew + skew @ skew / (1.0 + cosine)
