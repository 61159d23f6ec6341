"""Generated orchards like the paper's: one row of six trees, about 50 fruits.

Trees stand along +x at y = 0 and the robot drives the lane at negative y, and may come round the
row's end into the narrower lane beyond it to look from the far side. Each tree's nominal stop
faces it (yaw = +pi/2) with the arm base a small gap outside the canopy. About two thirds of the
fruits hang on the lane-facing side within the arm's reach from that stop; the rest are placed
where the arm cannot get to from there (behind the trunk, too high, or deep in the canopy), as in
the paper, whose basic system harvested 66 %. Reach is judged from the shoulder with a margin band,
so no fruit sits on the border; the reachability map decides the truth later.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from description import (
    ARM_MOUNT_XYZ,
    BASE_LINK_HEIGHT,
    SHOULDER_HEIGHT_IN_LINK0,
)
from schemas.footprint import FOOTPRINT_LENGTH
from schemas.geometry import Pose2D
from schemas.world import Bounds, Branch, Canopy, Fruit, Leaf, Obstacle, Tree, Trunk, World

OUT_OF_REACH = ("behind", "high", "deep")


@dataclass(frozen=True)
class GeneratorConfig:
    tree_count: int = 6
    spacing_m: tuple[float, float] = (3.0, 4.0)
    fruit_total: tuple[int, int] = (46, 55)
    out_of_reach_share: float = 1 / 3
    reach_m: float = 0.80  # a fruit this close to the shoulder counts as in reach
    beyond_reach_m: float = 0.98  # and one this far as out of reach
    canopy_gap_m: tuple[float, float] = (0.25, 0.35)  # arm base to canopy surface, at the stop
    crate_count: tuple[int, int] = (1, 3)
    # The lane beyond the row, from the tree line, where the far side's stops are: the base
    # turns in place there inside its padded footprint (2.0 m left no path into tree 6's,
    # seed 11); the near lane keeps its 3.6 m for the crates and the drive.
    far_lane_m: float = 2.6


def generate_world(seed: int, config: GeneratorConfig = GeneratorConfig()) -> World:
    rng = np.random.default_rng(seed)
    trees, xs = [], _tree_positions(rng, config)
    for i, x in enumerate(xs):
        trees.append(_tree(rng, config, f"tree{i + 1}", x))
    fruits = _fruits(rng, config, trees)
    bounds = Bounds(x_min=xs[0] - 4.5, x_max=xs[-1] + 3.0, y_min=-3.6, y_max=config.far_lane_m)
    lane_y = float(np.mean([t.nominal_stop.y for t in trees]))
    return World(
        name=f"orchard-{seed}",
        seed=seed,
        bounds=bounds,
        robot_start=Pose2D(x=xs[0] - 3.0, y=lane_y, yaw=0.0),
        trees=trees,
        fruits=fruits,
        obstacles=_posts(xs) + _crates(rng, config, xs),
    )


def _tree_positions(rng: np.random.Generator, config: GeneratorConfig) -> list[float]:
    gaps = rng.uniform(*config.spacing_m, size=config.tree_count - 1)
    return [0.0, *np.cumsum(gaps).round(3).tolist()]


def _tree(rng: np.random.Generator, config: GeneratorConfig, tree_id: str, x: float) -> Tree:
    y = float(rng.uniform(-0.08, 0.08))
    radii = (rng.uniform(0.55, 0.8), rng.uniform(0.45, 0.65), rng.uniform(0.45, 0.6))
    center = (x, y, float(rng.uniform(1.05, 1.3)))
    canopy = Canopy(center=_r(center), radii=_r(radii))
    trunk = Trunk(position=_r((x, y)), radius=round(float(rng.uniform(0.06, 0.10)), 3),
                  height=round(center[2], 3))
    arm_base_y = y - radii[1] - rng.uniform(*config.canopy_gap_m)
    stop = Pose2D(x=round(x, 3), y=round(arm_base_y - ARM_MOUNT_XYZ[0], 3), yaw=math.pi / 2)
    return Tree(id=tree_id, trunk=trunk, canopy=canopy, branches=_branches(rng, canopy),
                foliage=_foliage(rng, canopy), nominal_stop=stop)


def _branches(rng: np.random.Generator, canopy: Canopy) -> list[Branch]:
    cx, cy, cz = canopy.center
    branches = []
    for _ in range(int(rng.integers(4, 8))):
        start = (cx, cy, cz + rng.uniform(-0.3, 0.2) * canopy.radii[2])
        direction = _unit(rng.normal(size=3) * (1, 1, 0.4) + (0, 0, 0.3))
        end = np.array(start) + direction * np.array(canopy.radii) * rng.uniform(0.6, 0.85)
        branches.append(Branch(start=_r(start), end=_r(end),
                               radius=round(float(rng.uniform(0.015, 0.03)), 3)))
    return branches


def _foliage(rng: np.random.Generator, canopy: Canopy) -> list[Leaf]:
    leaves = []
    for _ in range(int(rng.integers(18, 30))):
        point = _in_ellipsoid(rng, canopy, rng.uniform(0.3, 0.85))
        leaves.append(Leaf(center=_r(point), radius=round(float(rng.uniform(0.12, 0.2)), 3)))
    return leaves


def _fruits(rng: np.random.Generator, config: GeneratorConfig, trees: list[Tree]) -> list[Fruit]:
    total = int(rng.integers(config.fruit_total[0], config.fruit_total[1] + 1))
    per_tree = rng.multinomial(total, np.full(len(trees), 1 / len(trees)))
    fruits = []
    for tree, count in zip(trees, per_tree, strict=True):
        out = round(count * config.out_of_reach_share + rng.uniform(-0.5, 0.5))
        kinds = ["front"] * (int(count) - out) + list(rng.choice(OUT_OF_REACH, size=out,
                                                                 p=(0.45, 0.3, 0.25)))
        for kind in kinds:
            position, placed = _place(rng, config, tree, kind)
            fruits.append(Fruit(id=f"{tree.id}-f{len(fruits) + 1:02d}", tree_id=tree.id,
                                position=_r(position), placement=placed,
                                radius=round(float(rng.uniform(0.03, 0.05)), 3)))
    return fruits


def _place(rng: np.random.Generator, config: GeneratorConfig, tree: Tree,
           kind: str) -> tuple[np.ndarray, str]:
    """Rejection-sample a point of the wanted kind; 'behind' always exists as a fallback."""
    shoulder = _shoulder(tree.nominal_stop)
    canopy = tree.canopy
    for _ in range(4000):
        point = _candidate(rng, canopy, kind)
        if _fits(point, kind, canopy, shoulder, config):
            return point, kind
    return _place(rng, config, tree, "behind") if kind != "behind" else (point, kind)


def _candidate(rng: np.random.Generator, canopy: Canopy, kind: str) -> np.ndarray:
    depth = rng.uniform(0.15, 0.5) if kind == "deep" else rng.uniform(0.85, 1.0)
    return _in_ellipsoid(rng, canopy, depth)


def _fits(point: np.ndarray, kind: str, canopy: Canopy, shoulder: np.ndarray,
          config: GeneratorConfig) -> bool:
    reach = float(np.linalg.norm(point - shoulder))
    rel = (point - np.array(canopy.center)) / np.array(canopy.radii)
    if point[2] < 0.6:
        return False
    if kind == "front":
        return rel[1] < -0.25 and reach <= config.reach_m
    if reach < config.beyond_reach_m:
        return False
    if kind == "behind":
        return rel[1] > 0.15
    if kind == "high":
        return rel[2] > 0.5 and rel[1] < 0.15
    return rel[1] < 0.15  # deep, on the near half but out of reach


def _shoulder(stop: Pose2D) -> np.ndarray:
    forward = np.array([math.cos(stop.yaw), math.sin(stop.yaw)])
    arm_base = np.array([stop.x, stop.y]) + forward * ARM_MOUNT_XYZ[0]
    height = BASE_LINK_HEIGHT + ARM_MOUNT_XYZ[2] + SHOULDER_HEIGHT_IN_LINK0
    return np.array([arm_base[0], arm_base[1], height])


def _in_ellipsoid(rng: np.random.Generator, canopy: Canopy, depth: float) -> np.ndarray:
    return np.array(canopy.center) + _unit(rng.normal(size=3)) * np.array(canopy.radii) * depth


def _posts(xs: list[float]) -> list[Obstacle]:
    """Trellis posts in the tree line, between trees and at both ends of the row."""
    gaps = [(a + b) / 2 for a, b in itertools.pairwise(xs)]
    places = [xs[0] - 1.5, *gaps, xs[-1] + 1.5]
    return [Obstacle(id=f"post{i + 1}", kind="post", center=(round(x, 3), 0.0, 0.9),
                     size=(0.1, 0.1, 1.8)) for i, x in enumerate(places)]


def _crates(rng: np.random.Generator, config: GeneratorConfig, xs: list[float]) -> list[Obstacle]:
    """Harvest crates at the outer edge of the lane, clear of the straight drive."""
    crates = []
    for i in range(int(rng.integers(config.crate_count[0], config.crate_count[1] + 1))):
        x = rng.uniform(xs[0], xs[-1])
        y = rng.uniform(-3.2, -2.5 - FOOTPRINT_LENGTH / 4)
        crates.append(Obstacle(id=f"crate{i + 1}", kind="crate", center=_r((x, y, 0.2)),
                               size=(0.6, 0.4, 0.4), yaw=round(float(rng.uniform(-0.5, 0.5)), 3)))
    return crates


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _r(values) -> tuple:
    return tuple(round(float(v), 3) for v in values)
