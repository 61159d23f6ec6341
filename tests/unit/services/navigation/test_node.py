"""The navigation node over the in-memory fabric: goal validation and the lidar-updated grid."""

from __future__ import annotations

import base64
import math

import numpy as np
import pytest

from fabric.memory import MemoryTransport
from fabric.node import Node, Rejected
from schemas.base import Time
from schemas.failure import FailureCode
from schemas.geometry import FrameTransform, Pose2D, Quaternion, Twist2D, Vector3, compose
from schemas.navigation import NavigateGoal, OccupancyGrid
from schemas.sim import BaseState, FrameTransforms, LaserScan
from services.navigation.config import NavigationConfig
from services.navigation.node import NavigationService
from tests.unit.worldmap.test_grid import orchard, scan_of_wall

BASE = Pose2D(x=0.0, y=-1.5, yaw=0.0)
LASER_MOUNT = Pose2D(x=0.4, y=0.0, yaw=0.0)


def navigation(tmp_path, **config: object) -> tuple[NavigationService, Node, Node]:
    world_file = tmp_path / "world.json"
    world_file.write_text(orchard().model_dump_json())
    transport = MemoryTransport()
    service, sim = Node("navigation", "r", transport), Node("sim", "r", transport)
    nav = NavigationService(service, NavigationConfig(world=str(world_file), **config))
    return nav, service, sim


def publish_base(sim: Node, sim_time: float = 1.0) -> None:
    sim.publish(sim.keys.base_state, BaseState, sim_time=sim_time, pose=BASE,
                velocity=Twist2D(linear=0.0, angular=0.0))


def refusal(nav: NavigationService, x: float, y: float, yaw: float = 0.0) -> Rejected:
    with pytest.raises(Rejected) as refused:
        nav._validate(NavigateGoal(target=Pose2D(x=x, y=y, yaw=yaw)))
    return refused.value


def test_validate_names_each_problem(tmp_path) -> None:
    nav, _, sim = navigation(tmp_path)
    no_state = refusal(nav, 3.5, -1.3, math.pi / 2)
    assert str(no_state) == "no base state received yet on orchard/r/localise/base_state"
    assert no_state.code is FailureCode.NO_BASE_STATE  # the mission executor retries on it
    publish_base(sim)
    nav._validate(NavigateGoal(target=Pose2D(x=3.5, y=-1.3, yaw=math.pi / 2)))
    off_map = refusal(nav, 11.0, -1.3)
    assert str(off_map).startswith("goal (11.00, -1.30) is off the map")
    at_trunk = refusal(nav, 3.5, -0.5, math.pi / 2)
    assert "overlaps t2's trunk at (3.5" in str(at_trunk)
    at_edge = refusal(nav, 9.8, -1.3)
    assert "overlaps the map edge" in str(at_edge)
    assert {off_map.code, at_trunk.code, at_edge.code} == {FailureCode.NOT_REACHABLE}


def test_lidar_returns_join_the_published_grid(tmp_path) -> None:
    nav, service, sim = navigation(tmp_path, scan_obstacles=True)
    grids: list[OccupancyGrid] = []
    sim.subscribe(sim.keys.grid, OccupancyGrid, grids.append)
    sim.publish(sim.keys.tf_static, FrameTransforms, transforms=[FrameTransform(
        timestamp=Time.now(), parent_frame_id="base_link", child_frame_id="laser",
        translation=Vector3(x=LASER_MOUNT.x, y=0.0, z=0.3), rotation=Quaternion())])
    publish_base(sim)
    laser = compose(BASE, LASER_MOUNT)
    scan: LaserScan = scan_of_wall(2.5, laser)
    sim.publish(sim.keys.scan, LaserScan, **scan.model_dump(exclude={"header"}))
    nav._refresh_grid()
    grid = grids[-1]
    cells = np.frombuffer(base64.b64decode(grid.data), np.uint8).reshape(grid.height, grid.width)
    col = math.floor((2.5 - grid.origin_x) / grid.resolution)
    row = math.floor((-1.5 - grid.origin_y) / grid.resolution)
    assert cells[row, col] == 100
    blocked = refusal(nav, 2.5, -1.5)
    assert "a lidar return" in str(blocked) and blocked.code is FailureCode.NOT_REACHABLE
    assert service.bad_messages == 0


def test_the_sim_time_a_plan_took_is_read_from_the_base_states_stamps(tmp_path) -> None:
    nav, _, sim = navigation(tmp_path)
    publish_base(sim, 1.0)
    _, planned_from = nav._states.latest()
    assert planned_from is not None
    assert nav._waited_since(planned_from) == 0.0  # no newer state: nothing waited
    publish_base(sim, 3.25)  # the simulator ran on while the planner computed
    assert nav._waited_since(planned_from) == pytest.approx(2.25)
