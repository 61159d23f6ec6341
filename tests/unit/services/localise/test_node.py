"""The localiser's node on the in-memory fabric: an estimate for every odometry message, at its
sim time, at once; scans filtered on the service's own thread, the newest only; bad scans
dropped with the service still answering."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fabric.memory import MemoryBus, MemoryTransport
from fabric.node import Node
from schemas.geometry import Pose2D, Twist2D
from schemas.sim import BaseState, LaserScan, Odometry
from services.localise.config import LocaliseConfig
from services.localise.node import LocaliseService, laser_mount
from services.localise.particles import relative
from tests.unit.services.localise.test_particles import BEAMS, MISS, cast_ranges, two_trunk_world

STILL = Twist2D(linear=0.0, angular=0.0)
START = np.array([1.2, -1.5, 0.4])


@pytest.fixture
def localiser(tmp_path, monkeypatch):
    world = tmp_path / "world.json"
    start = Pose2D(x=START[0], y=START[1], yaw=START[2])
    world.write_text(two_trunk_world().model_copy(update={"robot_start": start})
                     .model_dump_json())
    # the hand-cast scan's laser sits where the URDF's does
    monkeypatch.setattr("tests.unit.services.localise.test_particles.MOUNT", laser_mount())
    bus = MemoryBus()
    node, sim = Node("localise", "t", MemoryTransport(bus)), Node("sim", "t", MemoryTransport(bus))
    service = LocaliseService(node, LocaliseConfig(world=str(world), initial_error_m=0.2,
                                                   initial_error_rad=0.05, seed=4))
    estimates: list[BaseState] = []
    sim.subscribe(sim.keys.base_state, BaseState, estimates.append)
    return service, sim, estimates


def odom(sim: Node, t: float, pose=(0.0, 0.0, 0.0)) -> None:
    sim.publish(sim.keys.odom, Odometry, sim_time=t, pose=Pose2D(x=pose[0], y=pose[1],
                                                                 yaw=pose[2]), twist=STILL)


def scan(sim: Node, t: float, base: np.ndarray, **override) -> None:
    fields = {"sim_time": t, "frame_id": "laser", "angle_min": float(BEAMS[0]),
              "angle_max": float(BEAMS[-1]), "angle_increment": float(BEAMS[1] - BEAMS[0]),
              "range_min": 0.05, "range_max": MISS - 1, "ranges": cast_ranges(base).tolist()}
    sim.publish(sim.keys.scan, LaserScan, **(fields | override))


def test_every_odometry_message_is_answered_at_once_at_its_time(localiser) -> None:
    _service, sim, estimates = localiser
    odom(sim, 0.04)
    odom(sim, 0.08, (0.1, 0.0, 0.05))
    assert [e.sim_time for e in estimates] == [0.04, 0.08]  # on the publisher's thread here
    first, second = (np.array([e.pose.x, e.pose.y, e.pose.yaw]) for e in estimates)
    assert np.hypot(*(first[:2] - START[:2])) == pytest.approx(0.2, abs=1e-9)
    np.testing.assert_allclose(relative(first, second), [0.1, 0.0, 0.05], atol=1e-9)
    assert np.array(estimates[0].covariance).reshape(3, 3)[0, 0] == pytest.approx(0.2 ** 2)


def test_scans_pull_the_estimate_onto_the_truth(localiser) -> None:
    service, sim, estimates = localiser
    odom(sim, 0.0)
    for step in range(1, 30):  # standing at the start, a scan a tenth of a second
        scan(sim, step * 0.1 - 0.05, START)
        odom(sim, step * 0.1)
        service._filter_pending()  # what the service's thread does when woken
    last = estimates[-1].pose
    assert math.hypot(last.x - START[0], last.y - START[1]) < 0.03
    assert abs(last.yaw - START[2]) < math.radians(1)


def test_a_scan_waits_for_the_odometry_after_it_and_a_stale_one_is_replaced(localiser) -> None:
    service, sim, _estimates = localiser
    odom(sim, 1.0)
    scan(sim, 1.02, START)
    service._filter_pending()
    assert service._scan is not None  # the odometry around 1.02 is still to come
    scan(sim, 1.03, START)
    assert service._scan.sim_time == 1.03  # the newest replaces the one not yet used
    odom(sim, 1.04)
    service._filter_pending()
    assert service._scan is None and service._filtered_at is not None


def test_a_bad_scan_is_dropped_and_odometry_still_answered(localiser, caplog) -> None:
    service, sim, estimates = localiser
    odom(sim, 1.0)
    scan(sim, 1.0, START, ranges=[1.0, float("nan"), 2.0], angle_min=0.0, angle_max=0.2,
         angle_increment=0.1)
    scan(sim, 1.0, START, ranges=[])  # nothing seen: nothing to weigh by
    service._filter_pending()
    odom(sim, 1.04, (0.01, 0.0, 0.0))
    assert estimates[-1].sim_time == 1.04
    assert np.isfinite([estimates[-1].pose.x, estimates[-1].pose.y]).all()
