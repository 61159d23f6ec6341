"""Issue 4's acceptance: every candidate base pose against its IRM entry, the station counts
of both methods, every fruit assigned or explained, coverage against a brute-force search,
stations that stay in their lane and grasps the pick refuses (every planned grasp in
PyBullet, the footprint by plain geometry: tests/integration/services/harvest/placement/)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from schemas.footprint import FOOTPRINT_LENGTH, FOOTPRINT_WIDTH
from services.harvest.arm import ik
from services.harvest.placement.planner import PlanningMaps, plan_bases
from tests.placement_plans import SEEDS, plan_worlds
from worldmap.footprint import Footprint
from worldmap.grid import grid_from_world

# Stations per seed, as measured when the planner was accepted and again when the generator
# came to hang fruit on the trees' wood (worlds of 70, 51 and 70 fruits; it was 14/27, 13/24,
# 18/30 on the reach-placed worlds of 53-54): a change in either count is a change in what the
# planner decides, to be explained, not absorbed.
STATIONS = {1: {"cover": 14, "paper": 33}, 2: {"cover": 16, "paper": 20},
            3: {"cover": 16, "paper": 30}}


@pytest.fixture(scope="module")
def maps() -> PlanningMaps:
    return PlanningMaps.load()


@pytest.fixture(scope="module")
def plans(maps):
    return plan_worlds(maps)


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
