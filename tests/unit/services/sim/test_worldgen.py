"""The world generator grows trees and hangs their crop on the wood, knowing nothing of the
robot: the fruit's distances from the arm at a nominal stop fill the whole band the reachability
map must decide, and no fruit touches another or any wood."""

from __future__ import annotations

import collections
import math
from pathlib import Path

import numpy as np
import pytest

from description import ARM_MOUNT_XYZ, BASE_LINK_HEIGHT, SHOULDER_HEIGHT_IN_LINK0
from schemas.footprint import FOOTPRINT_LENGTH, FOOTPRINT_MARGIN_M
from schemas.world import Fruit, Tree, World
from services.sim import worldgen
from services.sim.worldgen import generate_world

SEEDS = range(20)


@pytest.fixture(scope="module")
def worlds() -> list[World]:
    return [generate_world(seed) for seed in SEEDS]


def _shoulder(tree: Tree) -> np.ndarray:
    stop = tree.nominal_stop
    forward = np.array([math.cos(stop.yaw), math.sin(stop.yaw)])
    arm_base = np.array([stop.x, stop.y]) + forward * ARM_MOUNT_XYZ[0]
    return np.array([*arm_base, BASE_LINK_HEIGHT + ARM_MOUNT_XYZ[2] + SHOULDER_HEIGHT_IN_LINK0])


def test_fruit_fills_every_5_cm_of_distance_from_the_shoulder_between_half_a_metre_and_1_3(
        worlds: list[World]) -> None:
    distances = [np.linalg.norm(np.array(f.position) - _shoulder(w.tree(f.tree_id)))
                 for w in worlds for f in w.fruits]
    counts, edges = np.histogram(distances, bins=np.linspace(0.5, 1.3, 17))
    empty = [f"{low:.2f}-{low + 0.05:.2f} m" for low, n in zip(edges, counts, strict=False)
             if n == 0]
    assert not empty, f"no fruit at {empty}"


def _to_cylinder(point: np.ndarray, start: np.ndarray,
                 end: np.ndarray) -> tuple[float, float, float]:
    """`point` from a cylinder's axis (radial distance, distance along it from `start`) and
    the axis's length."""
    axis = end - start
    length = float(np.linalg.norm(axis))
    along = float((point - start) @ axis / length)
    radial = float(np.linalg.norm(point - start - axis * along / length))
    return radial, along, length


def _overlaps_cylinder(fruit: Fruit, start, end, radius: float) -> bool:
    """Whether the fruit's sphere meets the solid cylinder as the simulator builds it, with flat
    ends."""
    radial, along, length = _to_cylinder(np.array(fruit.position), np.array(start, float),
                                         np.array(end, float))
    beyond = max(0.0, -along, along - length)  # past a flat end
    outside = max(0.0, radial - radius)
    return math.hypot(beyond, outside) < fruit.radius


def _wood(tree: Tree) -> list[tuple[tuple, tuple, float]]:
    trunk = tree.trunk
    return [((*trunk.position, 0.0), (*trunk.position, trunk.height), trunk.radius),
            *((b.start, b.end, b.radius) for b in tree.branches)]


def test_no_fruit_touches_another_or_any_wood(worlds: list[World]) -> None:
    for world in worlds:
        wood = [rod for tree in world.trees for rod in _wood(tree)]
        for i, fruit in enumerate(world.fruits):
            assert not any(_overlaps_cylinder(fruit, *rod) for rod in wood), fruit.id
            for other in world.fruits[i + 1:]:
                gap = math.dist(fruit.position, other.position) - fruit.radius - other.radius
                assert gap > 0, (world.seed, fruit.id, other.id)


def test_each_fruit_hangs_on_a_short_stem_below_a_spur_on_its_branch(worlds: list[World]) -> None:
    for world in worlds:
        for fruit in world.fruits:
            assert fruit.stem is not None and fruit.branch is not None
            branch = world.tree(fruit.tree_id).branches[fruit.branch]
            top = np.add(fruit.position, [0.0, 0.0, fruit.radius])
            assert fruit.stem[2] > fruit.position[2], fruit.id
            assert np.linalg.norm(top - fruit.stem) < 0.1, fruit.id
            radial, along, length = _to_cylinder(np.array(fruit.stem), np.array(branch.start),
                                                 np.array(branch.end))
            assert -0.002 <= along <= length + 0.002, fruit.id  # the 1 mm of rounding
            assert radial < branch.radius + 0.035, fruit.id
            assert 0.03 <= fruit.radius <= 0.05


def test_rows_carry_40_to_70_fruits_in_clusters_of_one_to_four_on_both_shapes(
        worlds: list[World]) -> None:
    sizes, shapes = collections.Counter(), collections.Counter()
    for world in worlds:
        assert 40 <= len(world.fruits) <= 70, world.seed
        sizes.update(collections.Counter((f.tree_id, f.stem) for f in world.fruits).values())
        shapes.update(_shape(tree) for tree in world.trees)
    assert set(sizes) == {1, 2, 3, 4}
    assert shapes["spindle"] >= 30 and shapes["open centre"] >= 30, shapes


def _shape(tree: Tree) -> str:
    """A spindle's leader stands straight up from its trunk; an open centre has none."""
    leader = any(b.start[:2] == b.end[:2] == tree.trunk.position for b in tree.branches)
    return "spindle" if leader else "open centre"


def test_the_crop_is_densest_on_the_outer_shell_and_in_the_lower_two_thirds(
        worlds: list[World]) -> None:
    outer = lower = total = 0
    for world in worlds:
        for fruit in world.fruits:
            tree = world.tree(fruit.tree_id)
            ends = np.array([p for b in tree.branches for p in (b.start, b.end)])
            spread = np.linalg.norm(ends[:, :2] - tree.trunk.position, axis=1).max()
            bottom, top = ends[:, 2].min(), ends[:, 2].max()
            outer += math.dist(fruit.position[:2], tree.trunk.position) > spread / 2
            lower += fruit.position[2] < bottom + (top - bottom) * 2 / 3
            total += 1
    assert outer / total > 0.7 and lower / total > 0.75, (outer / total, lower / total)


def test_the_base_at_each_stop_keeps_its_margin_clear_of_the_widest_canopy(
        worlds: list[World]) -> None:
    for world in worlds:
        for tree in world.trees:
            stop = tree.nominal_stop
            bumper = stop.y + FOOTPRINT_LENGTH / 2 + FOOTPRINT_MARGIN_M
            nearest = min([*(f.position[1] - f.radius for f in world.fruits),
                           *(min(b.start[1], b.end[1]) - b.radius for b in tree.branches),
                           *(leaf.center[1] - leaf.radius for leaf in tree.foliage)])
            assert bumper < nearest, (world.seed, tree.id)


def test_the_same_seed_gives_the_same_world_and_others_differ() -> None:
    assert generate_world(7) == generate_world(7)
    a, b = generate_world(7), generate_world(8)
    assert [f.position for f in a.fruits] != [f.position for f in b.fruits]
    assert a.trees[0].branches != b.trees[0].branches


def test_the_generator_knows_nothing_of_the_robot() -> None:
    assert "description" not in Path(worldgen.__file__).read_text()
