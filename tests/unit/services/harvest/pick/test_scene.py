"""The pick's collision world: trees into link0, and verdicts that agree with Pinocchio's own."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

import description
from schemas.geometry import Pose2D
from services.harvest.pick.scene import (
    PlanningScene,
    Rod,
    arm_base_to_map,
    map_to_arm_base,
    tree_obstacles,
)
from services.sim.worldgen import generate_world


def test_map_points_land_in_link0_as_pinocchio_places_link0() -> None:
    base = Pose2D(x=1.5, y=-2.0, yaw=0.7)
    model = pin.buildModelFromUrdf(str(description.URDF_PATH))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    map_base = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, base.yaw),
                       np.array([base.x, base.y, description.BASE_LINK_HEIGHT]))
    link0 = map_base * data.oMf[model.getFrameId(description.ARM_BASE_FRAME)]
    points = np.random.default_rng(0).uniform(-3.0, 3.0, (5, 3))
    expected = np.array([link0.inverse() * p for p in points])
    np.testing.assert_allclose(map_to_arm_base(points, base), expected, atol=1e-12)


def test_only_the_wood_within_reach_is_kept() -> None:
    world = generate_world(11)
    tree = world.trees[0]
    rods = tree_obstacles(world.trees, tree.nominal_stop)
    names = {r.name for r in rods}
    own = {f"{tree.id}/trunk"} | {f"{tree.id}/branch_{i}" for i in range(len(tree.branches))}
    # the neighbours' wood is out of reach, and so is the far side of the tree's own top
    assert f"{tree.id}/trunk" in names and 1 < len(names) < len(own) and names <= own
    trunk = next(r for r in rods if r.name.endswith("trunk"))
    assert not trunk.capped and trunk.radius == tree.trunk.radius
    ground = -(description.BASE_LINK_HEIGHT + description.ARM_MOUNT_XYZ[2])
    assert math.isclose(trunk.start[2], ground, abs_tol=1e-12)  # standing on the ground


def test_a_tcp_in_a_trunk_is_a_collision_with_it() -> None:
    kinematics = PlanningScene().kinematics
    q = np.array([0.0, -0.5, -1.5, 0.0, -1.0, 0.0])
    tcp = kinematics.frames(q[None]).tool_position[:, 0]
    up = np.array([0.0, 0.0, 0.5])
    trunk = Rod("trunk", tcp - up, tcp + up, 0.05, capped=False)
    assert PlanningScene().valid(q)
    scene = PlanningScene([trunk])
    assert not scene.valid(q)
    assert any("trunk" in pair for pair in scene.colliding_pairs(q))


def test_verdicts_agree_with_every_pair_checked(orchard) -> None:
    rng = np.random.default_rng(3)
    scene = orchard.scene
    q = rng.uniform(scene.kinematics.lower, scene.kinematics.upper, (400, 6))
    verdicts = np.array([scene.valid(x) for x in q])
    assert 0.2 < verdicts.mean() < 0.9  # both kinds are tested
    assert all(v == (not scene.colliding_pairs(x)) for v, x in zip(verdicts, q, strict=True))
    trees = {pair[1].split("/")[0] for x in q for pair in scene.colliding_pairs(x)}
    assert "tree1" in trees


def _segment_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    t = np.clip(np.dot(point - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.linalg.norm(point - (a + t * (b - a))))


def test_the_wood_kept_is_all_within_reach_measured_in_the_map() -> None:
    """Distances in `map`, from link0's origin placed there by arm_base_to_map, over poses all
    around the trees and reaches from short to long."""
    rng = np.random.default_rng(5)
    checked = kept = 0
    for seed in (1, 2, 11):
        world = generate_world(seed)
        rods = {f"{t.id}/trunk": ((*t.trunk.position, 0.0), (*t.trunk.position, t.trunk.height),
                                  t.trunk.radius) for t in world.trees}
        rods |= {f"{t.id}/branch_{i}": (b.start, b.end, b.radius) for t in world.trees
                 for i, b in enumerate(t.branches)}
        for _ in range(60):
            tree = world.trees[rng.integers(len(world.trees))]
            base = Pose2D(x=tree.trunk.position[0] + rng.uniform(-2.5, 2.5),
                          y=tree.trunk.position[1] + rng.uniform(-2.5, 2.5),
                          yaw=rng.uniform(-math.pi, math.pi))
            reach = rng.uniform(0.3, 2.0)
            origin = arm_base_to_map(np.zeros((1, 3)), base)[0]
            gaps = {name: _segment_distance(origin, np.array(a, float), np.array(b, float)) - r
                    for name, (a, b, r) in rods.items()}
            expected = {name for name, gap in gaps.items() if gap <= reach}
            got = {r.name for r in tree_obstacles(world.trees, base, reach)}
            borderline = {name for name, gap in gaps.items() if abs(gap - reach) < 1e-9}
            assert got - borderline == expected - borderline
            checked, kept = checked + 1, kept + len(got)
    assert kept > checked  # near wood is in most scenes, so both verdicts are tested
