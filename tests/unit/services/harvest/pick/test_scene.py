"""The pick's collision world: trees and the world's boxes into link0, and verdicts that agree
with Pinocchio's own."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import description
from schemas.geometry import Pose2D
from schemas.world import Obstacle
from services.harvest.pick.scene import (
    REACH_M,
    PlanningScene,
    Rod,
    arm_base_to_map,
    map_to_arm_base,
    world_obstacles,
)
from services.sim.worldgen import generate_world
from tests.unit.services.harvest.pick.conftest import tcp_in_link0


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
    rods = world_obstacles(world.trees, [], tree.nominal_stop)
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


# An arm reaching ahead and down, its tcp and hand well clear of the Husky and the ground
AHEAD = np.array([0.0, -0.5, -1.5, 0.0, -1.0, 0.0])


def _post(name: str, x: float, y: float) -> Obstacle:
    return Obstacle(id=name, kind="post", center=(x, y, 0.9), size=(0.1, 0.1, 1.8))


def test_a_post_where_the_arm_reaches_is_a_collision_with_it() -> None:
    base = Pose2D(x=3.0, y=-1.0, yaw=0.7)
    tcp = arm_base_to_map(tcp_in_link0(AHEAD)[0][None], base)[0]  # by Pinocchio's own frames
    post = _post("post6", tcp[0], tcp[1])
    assert PlanningScene(world_obstacles([], [], base)).valid(AHEAD)
    scene = PlanningScene(world_obstacles([], [post], base))
    assert not scene.valid(AHEAD)
    assert any("post6" in pair for pair in scene.colliding_pairs(AHEAD))


@pytest.mark.parametrize("base_yaw", [0.0, 0.7, -2.0])
def test_a_crate_is_turned_by_its_yaw(base_yaw: float) -> None:
    """A long, thin crate beside the arm: turned 60 degrees off the arm's plane its long axis
    runs through the tcp, along the plane it misses the whole arm. Ignoring its yaw, the base's
    or the sense of either fails one of the two."""
    base = Pose2D(x=-1.0, y=2.0, yaw=base_yaw)
    tcp = arm_base_to_map(tcp_in_link0(AHEAD)[0][None], base)[0]
    turn = math.pi / 3
    center = tcp + 0.4 * np.array([math.cos(base_yaw + turn), math.sin(base_yaw + turn), 0.0])

    def crate(yaw: float) -> Obstacle:
        return Obstacle(id="crate1", kind="crate", center=tuple(center), size=(1.0, 0.06, 0.06),
                        yaw=yaw)

    assert not PlanningScene(world_obstacles([], [crate(base_yaw + turn)], base)).valid(AHEAD)
    assert PlanningScene(world_obstacles([], [crate(base_yaw)], base)).valid(AHEAD)


def test_only_the_boxes_within_reach_are_kept() -> None:
    """A post whose bounding sphere comes just within the reach of link0 is kept, one whose
    sphere stays just beyond it is left out; measured in `map`."""
    base = Pose2D(x=1.0, y=1.0, yaw=-0.4)
    origin = arm_base_to_map(np.zeros((1, 3)), base)[0]
    sphere = math.hypot(0.05, 0.05, 0.9)  # a post's half diagonal
    rise = 0.9 - origin[2]  # from link0 up to the post's centre

    def post_at(name: str, gap: float, heading: float) -> Obstacle:
        across = math.sqrt((REACH_M + sphere + gap) ** 2 - rise**2)
        return _post(name, origin[0] + across * math.cos(heading),
                     origin[1] + across * math.sin(heading))

    posts = [post_at("near", -0.01, 0.3), post_at("far", 0.01, 2.0)]
    assert {b.name for b in world_obstacles([], posts, base)} == {"near"}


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
            got = {r.name for r in world_obstacles(world.trees, [], base, reach)}
            borderline = {name for name, gap in gaps.items() if abs(gap - reach) < 1e-9}
            assert got - borderline == expected - borderline
            checked, kept = checked + 1, kept + len(got)
    assert kept > checked  # near wood is in most scenes, so both verdicts are tested
