"""Issue 4's acceptance: every planned grasp checked by PyBullet's forward kinematics and contact
queries on the URDF (not the planner's numpy kinematics or Pinocchio collision model), the
footprint by plain geometry against the world, coverage against a brute-force search, and the
cover method against the paper's grouping."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest
from scipy.spatial.transform import Rotation

from description import (
    ARM_BASE_FRAME,
    BASE_LINK_HEIGHT,
    FOOTPRINT_LENGTH,
    FOOTPRINT_WIDTH,
    TOOL_FRAME,
    URDF_PATH,
)
from schemas.sim import ARM_JOINTS
from services.harvest.arm import ik
from services.harvest.placement.plan import FruitTarget
from services.harvest.placement.planner import PlanningMaps, WorldContext, plan_bases
from services.sim.worldgen import generate_world
from worldmap.footprint import Footprint
from worldmap.grid import grid_from_world

SEEDS = (1, 2, 3)
# Stations per seed (worlds of 53-54 fruits), as measured when the planner was accepted: a change
# in either count is a change in what the planner decides, to be explained, not absorbed.
STATIONS = {1: {"cover": 14, "paper": 27}, 2: {"cover": 13, "paper": 24},
            3: {"cover": 18, "paper": 30}}
TCP_TOLERANCE_M = 0.015
APPROACH_CONE_DEG = 60.0  # the map's harvest cone, which the planner's approach cone defaults to
ARM_LINKS = ("link1", "link2", "link3", "link4", "link5", "link6", "camera_link")
CHAIN = {"link1": 1, "link2": 2, "link3": 3, "link4": 4, "link5": 5, "link6": 6,
         "camera_link": 6}


@pytest.fixture(scope="module")
def maps() -> PlanningMaps:
    return PlanningMaps.load()


@pytest.fixture(scope="module")
def plans(maps):
    result = {}
    for seed in SEEDS:
        world = generate_world(seed)
        fruits = [FruitTarget(f.id, f.position, f.tree_id) for f in world.fruits]
        context = WorldContext.build(world, maps)
        result[seed] = (world, fruits, {
            method: plan_bases(fruits, world, maps, maps.config.model_copy(
                update={"method": method}), context=context)
            for method in ("cover", "paper")})
    return result


class Bullet:
    """The URDF in a DIRECT PyBullet client, base_link placed by hand."""

    def __init__(self) -> None:
        self.client = pb.connect(pb.DIRECT)
        self.robot = pb.loadURDF(str(URDF_PATH), useFixedBase=True, physicsClientId=self.client)
        self.links = {pb.getBodyInfo(self.robot, physicsClientId=self.client)[0].decode(): -1}
        self.joints = {}
        for j in range(pb.getNumJoints(self.robot, physicsClientId=self.client)):
            info = pb.getJointInfo(self.robot, j, physicsClientId=self.client)
            self.links[info[12].decode()] = j
            self.joints[info[1].decode()] = (j, info[8], info[9])

    def place(self, x: float, y: float, yaw: float, q: list[float]) -> None:
        pb.resetBasePositionAndOrientation(
            self.robot, (x, y, BASE_LINK_HEIGHT), pb.getQuaternionFromEuler((0, 0, yaw)),
            physicsClientId=self.client)
        for name, angle in zip(ARM_JOINTS, q, strict=True):
            pb.resetJointState(self.robot, self.joints[name][0], angle,
                               physicsClientId=self.client)

    def frame(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        state = pb.getLinkState(self.robot, self.links[link], computeForwardKinematics=True,
                                physicsClientId=self.client)
        rotation = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.array(state[4]), rotation

    def within_limits(self, q: list[float]) -> bool:
        return all(lo - 1e-9 <= a <= hi + 1e-9 for a, (_, lo, hi) in
                   zip(q, (self.joints[n] for n in ARM_JOINTS), strict=True))

    def touching(self) -> list[tuple[str, str]]:
        body = [n for n in self.links if n not in ARM_LINKS and n != "tcp"
                and not n.startswith("camera_color")]
        pairs = [(a, b) for a in ARM_LINKS[1:] for b in body]
        pairs += [(a, b) for i, a in enumerate(ARM_LINKS) for b in ARM_LINKS[i + 1:]
                  if abs(CHAIN[a] - CHAIN[b]) >= 2]
        hits = []
        for a, b in pairs:
            points = pb.getClosestPoints(self.robot, self.robot, 0.0, self.links[a],
                                         self.links[b], physicsClientId=self.client)
            if any(p[8] < 0.0 for p in points):
                hits.append((a, b))
        for link in ARM_LINKS[1:]:
            low, _ = pb.getAABB(self.robot, self.links[link], physicsClientId=self.client)
            if low[2] < 0.0:
                hits.append((link, "ground"))
        return hits


def footprint_clear(world, x: float, y: float, yaw: float) -> bool:
    """The bare Husky rectangle against trunks (circles), obstacles (boxes) and the bounds."""
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = FOOTPRINT_LENGTH / 2, FOOTPRINT_WIDTH / 2
    corners = np.array([[x + c * u - s * v, y + s * u + c * v]
                        for u in (-hl, hl) for v in (-hw, hw)])
    b = world.bounds
    if corners[:, 0].min() < b.x_min or corners[:, 0].max() > b.x_max \
            or corners[:, 1].min() < b.y_min or corners[:, 1].max() > b.y_max:
        return False
    for tree in world.trees:
        dx, dy = tree.trunk.position[0] - x, tree.trunk.position[1] - y
        u, v = c * dx + s * dy, -s * dx + c * dy
        if math.hypot(max(abs(u) - hl, 0.0), max(abs(v) - hw, 0.0)) <= tree.trunk.radius:
            return False
    for box in world.obstacles:
        bc, bs = math.cos(box.yaw), math.sin(box.yaw)
        other = np.array([[box.center[0] + bc * u - bs * v, box.center[1] + bs * u + bc * v]
                          for u in (-box.size[0] / 2, box.size[0] / 2)
                          for v in (-box.size[1] / 2, box.size[1] / 2)])
        if _overlap(corners, other, [(c, s), (-s, c), (bc, bs), (-bs, bc)]):
            return False
    return True


def _overlap(a: np.ndarray, b: np.ndarray, axes) -> bool:
    for axis in axes:
        pa, pb_ = a @ np.array(axis), b @ np.array(axis)
        if pa.max() < pb_.min() or pb_.max() < pa.min():
            return False
    return True


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("method", ["cover", "paper"])
def test_every_grasp_checks_out_in_pybullet(plans, seed, method):
    world, fruits, by_method = plans[seed]
    plan = by_method[method]
    where = {f.id: np.array(f.position) for f in fruits}
    bullet = Bullet()
    checked = 0
    for station in plan.stations:
        x, y, yaw = station.base
        assert -math.pi - 1e-9 <= yaw <= math.pi + 1e-9, station.base
        assert footprint_clear(world, x, y, yaw), station.base
        for fruit_id, q in station.grasp_joints.items():
            bullet.place(x, y, yaw, q)
            tcp, tool = bullet.frame(TOOL_FRAME)
            origin, rotation = bullet.frame(ARM_BASE_FRAME)
            assert np.linalg.norm(tcp - where[fruit_id]) <= TCP_TOLERANCE_M, fruit_id
            # the row runs along x and the base faces it within the yaw limit, from either side
            into_row = np.array([0.0, math.copysign(1.0, math.sin(yaw)), 0.0])
            assert tool[:, 2] @ into_row >= math.cos(math.radians(APPROACH_CONE_DEG)) - 1e-3, \
                (fruit_id, "approaches from outside the cone")
            assert bullet.within_limits(q), fruit_id
            assert bullet.touching() == [], fruit_id
            assert (rotation.T @ (where[fruit_id] - origin))[0] >= 0.4 - 1e-6, fruit_id
            checked += 1
    assert checked == sum(len(s.fruit_ids) for s in plan.stations) > 0.6 * len(fruits)


@pytest.mark.parametrize("seed", SEEDS)
def test_cover_uses_no_more_stations_than_the_paper(plans, seed):
    _, _, by_method = plans[seed]
    cover, paper = len(by_method["cover"].stations), len(by_method["paper"].stations)
    print(f"seed {seed}: cover {cover} stations {by_method['cover'].drive_length_m:.1f} m, "
          f"paper {paper} stations {by_method['paper'].drive_length_m:.1f} m")
    assert (cover, paper) == (STATIONS[seed]["cover"], STATIONS[seed]["paper"])


@pytest.mark.parametrize("seed", SEEDS)
def test_every_candidate_puts_the_fruit_on_its_irm_entrys_tool_pose(maps, plans, seed):
    """Run back through the mount, each candidate base pose must hold the fruit where its IRM
    entry holds the tcp (x and y exactly, z within the height tolerance and bin), with the
    entry's approach turned by the base yaw facing the row within the cone, the yaw within the
    limit and the fruit at least min_front_m ahead."""
    world, fruits, by_method = plans[seed]
    where = {f.id: np.array(f.position) for f in fruits}
    config, irm = maps.config, maps.irm
    trunks = np.array([tree.trunk.position for tree in world.trees])
    along = math.atan(np.polyfit(trunks[:, 0], trunks[:, 1], 1)[0])  # the row's line, fitted
    checked = 0
    for fruit_id, c in by_method["cover"].candidates.items():
        local = maps.mount.fruit_in_arm(c.x, c.y, c.yaw, np.tile(where[fruit_id], (len(c), 1)))
        tcp = irm.tcp_position[c.entry]
        assert np.allclose(local[:, :2], tcp[:, :2], atol=1e-6), fruit_id
        assert np.all(np.abs(local[:, 2] - tcp[:, 2])
                      <= maps.z_tolerance + config.height_bin_m / 2 + 1e-9), fruit_id
        assert np.all(local[:, 0] >= config.min_front_m - 1e-9), fruit_id
        approach_in_arm = Rotation.from_quat(irm.tcp_quaternion[c.entry]).as_matrix()[:, :, 2]
        heading = np.arctan2(approach_in_arm[:, 1], approach_in_arm[:, 0]) + c.yaw
        facing = np.where(np.sin(c.yaw - along) > 0.0, along + math.pi / 2, along - math.pi / 2)
        horizontal = np.hypot(approach_in_arm[:, 0], approach_in_arm[:, 1])
        into_row = horizontal * np.cos(heading - facing)
        assert np.all(into_row >= math.cos(math.radians(maps.cone_deg)) - 1e-4), fruit_id
        relative = np.angle(np.exp(1j * (c.yaw - facing)))
        # 1e-4 rad: our line fit and the planner's principal axis of the trunks differ by ~1e-7
        assert np.all(np.abs(relative) <= math.radians(config.yaw_limit_deg) + 1e-4), fruit_id
        checked += len(c)
    assert checked > 10 * len(fruits)


def test_every_fruit_is_assigned_or_explained(plans):
    for _world, fruits, by_method in plans.values():
        for plan in by_method.values():
            assigned = [i for s in plan.stations for i in s.fruit_ids]
            explained = [u["id"] for u in plan.unreachable]
            assert sorted(assigned + explained) == sorted(f.id for f in fruits)
            assert all(u["reason"] for u in plan.unreachable)


def brute_force_reachable(maps: PlanningMaps, world, fruit: np.ndarray,
                          rng: np.random.Generator) -> bool:
    """Any base pose on a 0.1 m x 15 deg lattice facing the row, footprint clear (navigation's
    test, its margin), fruit 0.4 m ahead, and an IK solution from random restarts, approach within
    the cone, joint limits and collision-free: no map, no IRM."""
    config = maps.config
    footprint = Footprint(grid_from_world(world, config.grid_resolution_m), FOOTPRINT_LENGTH,
                          FOOTPRINT_WIDTH, config.footprint_margin_m)
    kinematics, checker, mount = maps.kinematics, maps.checker, maps.mount
    poses = []
    for facing in (math.pi / 2, -math.pi / 2):
        for relative in np.deg2rad(np.arange(-45, 46, 15)):
            yaw = facing + relative
            for distance in np.arange(0.4, 1.05, 0.1):
                for lateral in np.arange(-0.6, 0.61, 0.1):
                    c, s = math.cos(yaw), math.sin(yaw)
                    arm = fruit[:2] - distance * np.array([c, s]) + lateral * np.array([-s, c])
                    x, y = arm - np.array([c * mount.xy[0], s * mount.xy[0]])
                    if not footprint.collides(x, y, yaw):
                        poses.append((x, y, yaw, facing))
    if not poses:
        return False
    poses = np.array(poses)
    local = mount.fruit_in_arm(poses[:, 0], poses[:, 1], poses[:, 2],
                               np.tile(fruit, (len(poses), 1)))
    cone = math.cos(math.radians(maps.cone_deg))
    for _ in range(6):
        rows = np.repeat(np.arange(len(poses)), 4)
        direction = rng.normal(size=(len(rows), 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        relative = poses[rows, 2] - poses[rows, 3]
        into_row = np.stack((np.cos(-relative), np.sin(-relative), np.zeros(len(rows))), axis=1)
        keep = np.sum(direction * into_row, axis=1) >= cone
        rows, direction = rows[keep], direction[keep]
        seeds = rng.uniform(kinematics.lower, kinematics.upper, (len(rows), 6))
        solution = ik.solve(kinematics, seeds, local[rows], direction, 40)
        good = solution.converged & kinematics.within_limits(solution.q) & (local[rows, 0] >= 0.4)
        if good.any() and checker.collision_free(solution.q[good]).any():
            return True
    return False


def test_coverage_against_brute_force(maps, plans):
    """Of the fruits some collision-free base pose reaches, >= 95 % are assigned (seed 1)."""
    world, fruits, by_method = plans[SEEDS[0]]
    plan = by_method["cover"]
    assigned = {i for s in plan.stations for i in s.fruit_ids}
    rng = np.random.default_rng(0)
    missed = [f.id for f in fruits if f.id not in assigned
              and brute_force_reachable(maps, world, np.array(f.position), rng)]
    coverage = len(assigned) / (len(assigned) + len(missed))
    print(f"coverage {coverage:.3f} ({len(assigned)} assigned, brute force also reaches {missed})")
    assert coverage >= 0.95


def test_stations_facing_one_lane_stay_in_it(maps, plans):
    """Touring both sides, each lane's stations are its own: none across the row, and each
    lane's cover most of the fruits."""
    world, fruits, _ = plans[1]
    for facing, lane in ((math.pi / 2, -1.0), (-math.pi / 2, 1.0)):  # near lane: negative y
        plan = plan_bases(fruits, world, maps, facing=facing)
        assert plan.stations
        for station in plan.stations:
            x, y, yaw = station.base
            tree = min(world.trees, key=lambda t: abs(t.trunk.position[0] - x))
            assert (y - tree.canopy.center[1]) * lane > 0, station
            assert math.cos(yaw - facing) > 0, station  # it faces the row from that lane
        assert sum(len(s.fruit_ids) for s in plan.stations) > 0.7 * len(fruits)


def test_a_grasp_the_pick_refuses_sends_its_fruit_to_another_pose_or_none(maps, plans):
    world, fruits, by_method = plans[1]
    plain = by_method["cover"]
    refused = {plain.stations[0].base}  # the pick finds no grasp from the first station
    calls = []

    def check(base, fruit) -> bool:
        calls.append(base)
        return base not in refused

    plan = plan_bases(fruits, world, maps, grasp_check=check)
    assert calls and all(s.base not in refused for s in plan.stations)
    moved = set(plain.stations[0].fruit_ids)
    placed = {i for s in plan.stations for i in s.fruit_ids}
    unreachable = {u["id"] for u in plan.unreachable}
    assert moved <= placed | unreachable and moved & placed  # most find another station
    nothing = plan_bases(fruits[:5], world, maps, grasp_check=lambda base, fruit: False)
    assert not nothing.stations and len(nothing.unreachable) == 5
