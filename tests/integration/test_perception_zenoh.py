"""The fruit service over real Zenoh: the simulator and perception as their own processes, the
shipped detector and calibration, a client asking for fruits from a view of a tree."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fabric.action import ActionClient
from fabric.node import Node
from schemas.action import GoalStatus
from schemas.geometry import Pose2D
from schemas.perception import FruitList, FruitQuery, ImageAnnotations, SceneUpdate
from schemas.sim import (
    ArmTrajectoryFeedback,
    ArmTrajectoryGoal,
    ArmTrajectoryResult,
    JointState,
    TrajectoryPoint,
)
from schemas.world import Fruit
from tests.integration.probes import wait_for_queryable
from tests.integration.test_sim_zenoh import Latest
from tests.sim_worlds import one_tree_world

pytestmark = pytest.mark.integration
REPO = Path(__file__).resolve().parents[2]
LOOK_AHEAD = (0.0, 0.3, -1.9, 0.0, 0.0, 0.0)  # the camera level, looking along the base's x
# Before the canopy's face (y = -0.8), 0.6-0.75 m ahead of the camera at (2.19, -1.39, 1.04).
FRUITS = [Fruit(id=f"f{i}", tree_id="tree1", position=p, radius=r) for i, (p, r) in enumerate([
    ((2.05, -0.78, 1.00), 0.04), ((2.35, -0.80, 1.12), 0.035), ((2.22, -0.76, 0.93), 0.045),
    ((1.98, -0.82, 1.18), 0.04)])]


def _start(module: str, endpoint: str, config: dict) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", module, "--robot", "test", "--connect", endpoint,
         "--config-json", json.dumps(config)],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


@pytest.fixture
def fleet(make_node, zenoh_endpoint, tmp_path):
    world = one_tree_world(fruits=FRUITS, start=Pose2D(x=2.0, y=-2.2, yaw=math.pi / 2))
    (tmp_path / "world.json").write_text(world.model_dump_json())
    sim = _start("services.sim", zenoh_endpoint, {
        "world": str(tmp_path / "world.json"), "state_file": None,
        "camera": {"frame_interval_s": 0.0, "max_render_share": 1.0}})
    # the base's pose is the localiser's: started where the world says (the test is of the eye)
    localise = _start("services.localise", zenoh_endpoint, {
        "world": str(tmp_path / "world.json"), "initial_error_m": 0.0, "initial_error_rad": 0.0})
    perception = _start("services.perception", zenoh_endpoint, {})
    processes = (perception, localise, sim)
    client = make_node("client")
    try:
        for key in (client.keys.arm.send_goal, client.keys.fruits):
            _wait_for(client, key, seconds=90)  # the processes load the URDF, world, model
        yield client
    finally:
        for process in processes:
            process.send_signal(signal.SIGINT)
        for process in processes:
            try:
                process.wait(20)
            except subprocess.TimeoutExpired:
                process.kill()


def _wait_for(client: Node, key: str, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while True:
        try:
            return wait_for_queryable(client, key)
        except AssertionError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def _look(client: Node) -> None:
    arm = ActionClient(client, client.keys.arm, ArmTrajectoryGoal, ArmTrajectoryFeedback,
                       ArmTrajectoryResult)
    goal = ArmTrajectoryGoal(points=[TrajectoryPoint(positions=list(LOOK_AHEAD))])
    assert arm.send_goal(goal).result(timeout=30).status is GoalStatus.SUCCEEDED


def test_the_fruit_service_finds_the_fruits_in_view_within_a_second(fleet) -> None:
    client = fleet
    annotations = Latest(client, client.keys.detections, ImageAnnotations)
    scene = Latest(client, client.keys.fruit_markers, SceneUpdate)
    joints = Latest(client, client.keys.joint_states, JointState)
    _look(client)  # then the joint states of the new pose, which perception places the image by
    joints.wait_for(lambda state: np.allclose(state.position, LOOK_AHEAD, atol=1e-3))
    started = time.monotonic()
    reply = client.request(client.keys.fruits, FruitQuery(forget=True), FruitList, timeout=10)
    single_view_s = time.monotonic() - started
    assert single_view_s <= 1.0, single_view_s
    found = np.array([[f.position_map.x, f.position_map.y, f.position_map.z]
                      for f in reply.fruits])
    assert len(found) == len(FRUITS), reply
    for fruit in FRUITS:
        nearest = np.min(np.linalg.norm(found - np.array(fruit.position), axis=1))
        assert nearest < 0.03, (fruit.id, nearest)
    assert len(annotations.wait_for(lambda m: True).points) == reply.detections
    assert len(scene.wait_for(lambda m: True).entities) == len(FRUITS)
    again = client.request(client.keys.fruits, FruitQuery(), FruitList, timeout=10)
    assert {f.id for f in again.fruits} == {f.id for f in reply.fruits}  # fused, not doubled
    assert all(f.views == 2 for f in again.fruits)
