"""The OMPL planner: collision-free executed motion, determinism, goals it must refuse."""

from __future__ import annotations

import math

import pytest

from schemas.footprint import FOOTPRINT_LENGTH, FOOTPRINT_WIDTH
from schemas.geometry import Pose2D
from schemas.world import Bounds, Obstacle, World
from services.navigation.planner import (
    Planner,
    PlannerSettings,
    PlanningError,
    executed_poses,
)
from tests.unit.worldmap.test_grid import tree
from worldmap.footprint import Footprint
from worldmap.grid import grid_from_world

MARGIN = 0.10
START = Pose2D(x=0.0, y=-1.5, yaw=math.pi / 2)
GOAL = Pose2D(x=6.0, y=-1.5, yaw=math.pi / 2)


def walled_world() -> World:
    """A wall across the lane at x = 3 with a gap near the outer edge, y < -3."""
    wall = Obstacle(id="wall", center=(3.0, -0.75, 0.5), size=(0.2, 4.5, 1.0))
    return World(name="walled", seed=0, bounds=Bounds(x_min=-2, x_max=9, y_min=-4.5, y_max=1.5),
                 robot_start=START, trees=[tree("t1", 0.0), tree("t2", 6.0)], obstacles=[wall])


def planner(world: World, seed: int = 0, **settings: float) -> Planner:
    grid = grid_from_world(world, 0.05)
    return Planner(Footprint(grid, FOOTPRINT_LENGTH, FOOTPRINT_WIDTH, MARGIN),
                   Footprint(grid, FOOTPRINT_LENGTH, FOOTPRINT_WIDTH, 0.0),
                   PlannerSettings(seed=seed, **settings))


def test_path_through_the_gap_is_clear_along_the_executed_motion() -> None:
    p = planner(walled_world())
    plan = p.plan(START, GOAL)
    assert plan.waypoints[0] == START and plan.waypoints[-1] == GOAL
    assert min(w.y for w in plan.waypoints) < -3.0  # it went through the gap
    poses = list(executed_poses(list(plan.waypoints), list(plan.reversing), 0.02, 0.02))
    assert not any(p.padded.collides(*pose) for pose in poses)
    assert plan.length_m > math.dist((START.x, START.y), (GOAL.x, GOAL.y))


@pytest.mark.parametrize("seed", [0, 7])
def test_same_seed_same_path(seed: int) -> None:
    first = planner(walled_world(), seed=seed).plan(START, GOAL)
    again = planner(walled_world(), seed=seed).plan(START, GOAL)
    assert first.waypoints == again.waypoints


def test_goal_in_an_obstacle_is_refused_by_name() -> None:
    p = planner(walled_world())
    inside = Pose2D(x=3.1, y=-1.0, yaw=0.0)
    contact = p.goal_contact(inside)
    assert contact is not None and contact.what == "obstacle wall"
    with pytest.raises(PlanningError, match="goal footprint overlaps obstacle wall"):
        p.plan(START, inside)


def test_goal_behind_a_closed_wall_is_unreachable() -> None:
    closed = walled_world().model_copy(update={"obstacles": [
        Obstacle(id="wall", center=(3.0, -1.5, 0.5), size=(0.2, 6.0, 1.0))]})
    with pytest.raises(PlanningError, match="no collision-free path"):
        planner(closed, time_s=0.2, attempts=2).plan(START, GOAL)


def test_start_inside_the_margin_may_leave() -> None:
    near_trunk = Pose2D(x=6.0, y=-0.68, yaw=math.pi / 2)  # bumper 0.09 m from the trunk
    p = planner(walled_world())
    assert p.padded.collides(near_trunk.x, near_trunk.y, near_trunk.yaw)
    plan = p.plan(near_trunk, GOAL)
    assert plan.waypoints[-1] == GOAL
    assert plan.reversing[0]  # backing away: turning there would sweep the trunk


def test_a_start_too_tight_to_turn_in_backs_out_first() -> None:
    """An IRM station beside tree 5's trunk (far lane, default world): every way out begins
    with a turn that sweeps the padded footprint into the trunk, so the plan reverses first."""
    from services.sim.worldgen import generate_world

    p = planner(generate_world(11))
    start = Pose2D(x=13.34, y=0.78, yaw=-1.7036)
    goal = Pose2D(x=10.229, y=1.237, yaw=-math.pi / 2)
    assert not p.padded.collides(start.x, start.y, start.yaw)
    plan = p.plan(start, goal)
    assert plan.reversing[0] and plan.waypoints[1].yaw == start.yaw
    backed = math.hypot(plan.waypoints[1].x - start.x, plan.waypoints[1].y - start.y)
    assert 0.2 <= backed <= 1.5
    poses = list(executed_poses(list(plan.waypoints), list(plan.reversing), 0.02, 0.02))
    assert not any(p.bare.collides(*pose) for pose in poses)
    far = [pose for pose in poses if math.hypot(pose[0] - start.x, pose[1] - start.y) > 0.3]
    assert not any(p.padded.collides(*pose) for pose in far)
