"""The localiser beside the real simulator over Zenoh on loopback: the base driven down a lane of
trunks, the estimate held against the simulator's truth on its evaluation channel."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from schemas.geometry import Pose2D, Twist2D
from schemas.sim import BaseCommand, BaseState
from schemas.world import Obstacle, World
from services.localise.config import LocaliseConfig
from services.localise.node import LocaliseService
from services.sim.config import SimConfig
from services.sim.node import SimService
from tests.unit.worldmap.test_grid import orchard
from tests.waiting import wait_for

pytestmark = pytest.mark.integration

DRIVE_M, SPEED = 5.0, 0.6


def lane_world() -> World:
    """Three trunks along y = 0, a post and a crate across the lane: what a lidar can fix on."""
    return orchard([Obstacle(id="post1", kind="post", center=(1.8, -2.8, 0.6),
                             size=(0.1, 0.1, 1.2)),
                    Obstacle(id="crate1", kind="crate", center=(5.0, -3.0, 0.2),
                             size=(0.6, 0.4, 0.4))])


class Poses:
    """Estimates and truths by sim time."""

    def __init__(self) -> None:
        self.estimates: dict[float, Pose2D] = {}
        self.covariances: dict[float, list[float]] = {}
        self.truths: dict[float, Pose2D] = {}

    def on_estimate(self, message: BaseState) -> None:
        self.estimates[message.sim_time] = message.pose
        self.covariances[message.sim_time] = message.covariance

    def errors(self, after_s: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Position and yaw error at every sim time both were heard, from `after_s` on."""
        times = sorted(t for t in set(self.estimates) & set(self.truths) if t >= after_s)
        e = np.array([[self.estimates[t].x, self.estimates[t].y, self.estimates[t].yaw]
                      for t in times])
        g = np.array([[self.truths[t].x, self.truths[t].y, self.truths[t].yaw] for t in times])
        yaw = (e[:, 2] - g[:, 2] + math.pi) % (2 * math.pi) - math.pi
        return np.hypot(*(e[:, :2] - g[:, :2]).T), np.abs(yaw)


@pytest.fixture
def localised(make_node, tmp_path) -> Iterator:
    """Factory: the simulator (4x real time) and the localiser started on a lane world; returns
    the client node and the poses it hears. `withhold_scans`: the localiser never gets one."""
    world_file = tmp_path / "world.json"
    world_file.write_text(lane_world().model_dump_json())
    threads, nodes = [], []

    def start(withhold_scans: bool = False, **localise) -> tuple:
        sim_node, localise_node, client = (make_node(n) for n in ("sim", "localise", "client"))
        nodes.extend([sim_node, localise_node])
        poses = Poses()
        client.subscribe(client.keys.base_state, BaseState, poses.on_estimate)
        client.subscribe(client.keys.base_truth, BaseState,
                         lambda m: poses.truths.__setitem__(m.sim_time, m.pose))
        if withhold_scans:  # the localiser's node subscribes to everything but the scan
            subscribe = localise_node.subscribe
            localise_node.subscribe = lambda key, model, callback: (  # type: ignore[method-assign]
                None if key == localise_node.keys.scan else subscribe(key, model, callback))
        service = LocaliseService(localise_node, LocaliseConfig(world=str(world_file), **localise))
        sim = SimService(sim_node, SimConfig(world=str(world_file), real_time_factor=4.0,
                                             state_file=None, seed=3))
        for target in (service.run, sim.run):
            threads.append(threading.Thread(target=target, daemon=True))
            threads[-1].start()
        wait_for(lambda: poses.estimates and poses.truths, what="the first estimate")
        return client, poses

    yield start
    for node in nodes:
        node.shutdown.set()
    for thread in threads:
        thread.join(10)


def drive(client, poses: Poses, distance_m: float) -> None:
    """Straight down the lane at SPEED (commands well inside the base's 0.5 s watchdog)."""
    start = max(poses.truths.items())[1]
    deadline = time.monotonic() + 30
    while math.hypot(*(np.subtract(*((p.x, p.y) for p in (max(poses.truths.items())[1],
                                                            start))))) < distance_m:
        assert time.monotonic() < deadline, "the base did not get there"
        client.publish(client.keys.cmd_vel, BaseCommand, twist=Twist2D(linear=SPEED, angular=0))
        time.sleep(0.02)


def test_the_estimate_absorbs_the_initial_error_and_follows_the_truth(localised) -> None:
    client, poses = localised(initial_error_m=0.3, initial_error_rad=0.1)
    first, _ = poses.errors()
    assert first[0] == pytest.approx(0.3, abs=0.01)  # the estimate starts where it was put
    wait_for(lambda: max(poses.truths) > 3.0, what="three sim seconds")  # standing, scanning
    settled = [p for t, p in sorted(poses.estimates.items()) if 2.0 <= t <= 3.0]
    assert len(settled) > 2 and all(p == settled[0] for p in settled)  # standing, it holds
    spread = np.array(poses.covariances[max(poses.covariances)]).reshape(3, 3)
    assert np.all(np.linalg.eigvalsh(spread[:2, :2]) < 0.03 ** 2)
    drive(client, poses, DRIVE_M)
    position, yaw = poses.errors(after_s=3.0)
    assert len(position) > 50
    assert position.max() < 0.06 and yaw.max() < math.radians(2)
    assert np.sqrt(np.mean(position ** 2)) < 0.03


def test_on_odometry_alone_the_error_grows_past_ten_centimetres(localised) -> None:
    client, poses = localised(withhold_scans=True, initial_error_m=0.0, initial_error_rad=0.0)
    drive(client, poses, DRIVE_M)
    position, _ = poses.errors()
    assert position[0] < 0.01 and position[-1] > 0.10
