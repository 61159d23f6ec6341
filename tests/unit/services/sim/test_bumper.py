"""The bumper: which trunk, post or map edge the base's footprint meets, a blocked step that
stops the drive, at microseconds a step (the simulator's base against the world:
tests/integration/services/sim/test_bumper.py)."""

from __future__ import annotations

import itertools
import math
import time

import pytest

from schemas import footprint
from schemas.geometry import Pose2D
from schemas.world import Obstacle
from services.sim.bumper import Bumper
from services.sim.drive import DiffDrive
from tests.sim_worlds import one_tree_world
from worldmap.grid import MAP_EDGE

HALF_LENGTH = footprint.FOOTPRINT_LENGTH / 2
HALF_WIDTH = footprint.FOOTPRINT_WIDTH / 2
POST = Obstacle(id="post1", center=(-2.0, 0.0, 0.5), size=(0.2, 0.2, 1.0), yaw=0.3)


def test_bumper_names_trunks_obstacles_and_the_edge_exactly() -> None:
    bumper = Bumper(one_tree_world(obstacles=[POST]))
    assert bumper.hits(Pose2D(x=0.0, y=-1.5, yaw=0.0)) == []
    # the trunk (radius 0.1 at (2, 0)) a hair inside the front edge, then a hair outside it
    front = 2.0 - 0.1 - HALF_LENGTH
    [hit] = bumper.hits(Pose2D(x=front + 1e-4, y=0.0, yaw=0.0))
    assert hit.what == "tree1's trunk" and hit.x == pytest.approx(2.0 - 0.1, abs=1e-3)
    assert bumper.hits(Pose2D(x=front - 1e-4, y=0.0, yaw=0.0)) == []
    # a rotated post, met side-on
    assert [h.what for h in bumper.hits(Pose2D(x=-2.0, y=-0.3, yaw=0.0))] == ["obstacle post1"]
    assert bumper.hits(Pose2D(x=-2.0, y=-0.55, yaw=0.0)) == []
    # bounds y_min = -4: turned a quarter, the footprint's half length is what reaches out
    [edge] = bumper.hits(Pose2D(x=0.0, y=-4.0 + HALF_LENGTH - 1e-3, yaw=math.pi / 2))
    assert edge.what == MAP_EDGE and edge.y == -4.0
    assert bumper.hits(Pose2D(x=0.0, y=-4.0 + HALF_LENGTH + 1e-3, yaw=math.pi / 2)) == []


def test_a_blocked_step_stops_the_drive_where_it_was() -> None:
    bumper = Bumper(one_tree_world())
    drive = DiffDrive(Pose2D(x=0.0, y=0.0, yaw=0.0), timeout_s=0.5)
    hits, t = [], 0.0
    for _ in range(500):
        drive.command(1.0, 0.0, t)
        before = drive.pose
        hit = drive.step(0.01, t, bumper.blocked)
        t += 0.01
        if hit is not None:
            hits.append(hit)
            assert drive.pose == before and drive.linear == drive.angular == 0.0
    assert hits and {h.what for h in hits} == {"tree1's trunk"}
    assert 2.0 - 0.1 - 0.011 < drive.pose.x + HALF_LENGTH <= 2.0 - 0.1


def test_the_check_costs_microseconds_per_step() -> None:
    bumper = Bumper(one_tree_world(obstacles=[POST]))
    poses = [Pose2D(x=-3.0 + 0.01 * i, y=-1.5, yaw=0.001 * i) for i in range(600)]
    started = time.perf_counter()
    for before, after in itertools.pairwise(poses):
        bumper.blocked(before, after)
    per_step = (time.perf_counter() - started) / (len(poses) - 1)
    assert per_step < 100e-6  # ~5-10 us here; a sim step is ~30 us, and 500 run per second
