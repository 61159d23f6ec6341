"""The simulator's base obeys the world: it stops at a trunk, a post or the map edge, says what it
hit, and drives out again (the bumper alone: tests/unit/services/sim/test_bumper.py)."""

from __future__ import annotations

import math

import pytest

from schemas import footprint
from schemas.geometry import Pose2D
from schemas.world import Obstacle
from services.sim.simulator import Simulator
from tests.sim_worlds import one_tree_world
from worldmap.grid import MAP_EDGE

HALF_LENGTH = footprint.FOOTPRINT_LENGTH / 2
HALF_WIDTH = footprint.FOOTPRINT_WIDTH / 2
POST = Obstacle(id="post1", center=(-2.0, 0.0, 0.5), size=(0.2, 0.2, 1.0), yaw=0.3)
pytestmark = pytest.mark.integration


def _drive(sim: Simulator, linear: float, angular: float, seconds: float) -> None:
    for _ in range(round(seconds / sim.config.physics_step_s)):
        sim.command_base(linear, angular)
        sim.step()


def test_the_simulator_stops_the_base_at_a_trunk_and_reports_it(make_sim) -> None:
    sim = make_sim(one_tree_world(start=Pose2D(x=0.0, y=0.0, yaw=0.0)))
    assert sim.contacts() == []
    _drive(sim, 0.8, 0.0, 5.0)  # unchecked, this drove 3.9 m: through the trunk at x = 2
    front = sim.drive.pose.x + HALF_LENGTH
    assert 2.0 - 0.1 - 0.02 < front <= 2.0 - 0.1
    assert sim.drive.pose.y == pytest.approx(0.0, abs=1e-9)
    blocked = [c for c in sim.contacts() if c.blocked]
    assert [(c.body_a, c.body_b) for c in blocked] == [("base_link", "tree1's trunk")]
    assert blocked[0].position.x == pytest.approx(2.0 - 0.1, abs=0.02)
    # it backs away freely, and once clear the contact is gone
    _drive(sim, -0.5, 0.0, 1.0)
    assert sim.drive.pose.x + HALF_LENGTH < 1.6
    assert not any(c.blocked for c in sim.contacts())


def test_the_simulator_stops_the_base_at_the_map_edge_and_a_post(make_sim) -> None:
    sim = make_sim(one_tree_world(obstacles=[POST], start=Pose2D(x=0.0, y=-3.0, yaw=-math.pi / 2)))
    _drive(sim, 0.5, 0.0, 4.0)  # toward y_min = -4, 0.51 m behind the footprint's front
    assert -4.0 < sim.drive.pose.y - HALF_LENGTH < -4.0 + 0.02
    assert [c.body_b for c in sim.contacts() if c.blocked] == [MAP_EDGE]

    sim = make_sim(one_tree_world(obstacles=[POST], start=Pose2D(x=0.0, y=0.0, yaw=math.pi)))
    _drive(sim, 0.8, 0.0, 5.0)  # toward the post at x = -2
    assert [c.body_b for c in sim.contacts() if c.blocked] == ["obstacle post1"]
    assert sim.drive.pose.x - HALF_LENGTH > -2.0 + 0.1  # the post's half extent, and its turn
    assert sim.bumper.hits(sim.drive.pose) == []


def test_turning_in_place_into_a_post_is_stopped_too(make_sim) -> None:
    # beside the post, turning would sweep the footprint's corner into it
    sim = make_sim(one_tree_world(obstacles=[POST], start=Pose2D(x=-2.0, y=-0.5, yaw=0.0)))
    assert sim.bumper.hits(sim.drive.pose) == []
    _drive(sim, 0.0, 1.0, 3.0)
    assert sim.bumper.hits(sim.drive.pose) == []
    assert [c.body_b for c in sim.contacts() if c.blocked] == ["obstacle post1"]


def test_a_base_put_in_contact_may_drive_out(make_sim) -> None:
    sim = make_sim(one_tree_world(start=Pose2D(x=0.0, y=0.0, yaw=0.0)))
    sim.drive.pose = Pose2D(x=1.5, y=0.0, yaw=0.0)  # already overlapping the trunk
    _drive(sim, -0.5, 0.0, 1.0)
    assert sim.drive.pose.x < 1.1 and sim.bumper.hits(sim.drive.pose) == []
