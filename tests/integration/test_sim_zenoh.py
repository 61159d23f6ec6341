"""The simulator over real Zenoh: its service run in a thread, driven by a client node."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import description
from fabric.action import ActionClient, GoalRejected
from fabric.node import Node, RequestError
from schemas.action import GoalStatus
from schemas.geometry import Twist2D
from schemas.images import decode_depth_png, decode_jpeg
from schemas.sim import (
    ArmTrajectoryFeedback,
    ArmTrajectoryGoal,
    ArmTrajectoryResult,
    BaseCommand,
    BaseState,
    CameraFrame,
    CameraRequest,
    Clock,
    CompressedImage,
    Contacts,
    FrameTransforms,
    GripperRequest,
    GripperResponse,
    JointState,
    TrajectoryPoint,
)
from schemas.world import Leaf
from services.sim.config import SimConfig
from services.sim.node import SimService
from tests.integration.probes import RawRequest, wait_for_queryable
from tests.sim_worlds import one_tree_world

pytestmark = pytest.mark.integration


class Latest:
    """The newest message on a key, and how many came."""

    def __init__(self, node: Node, key: str, model: type) -> None:
        self.message = None
        self.count = 0
        self._arrived = threading.Condition()
        node.subscribe(key, model, self._on)

    def _on(self, message) -> None:
        with self._arrived:
            self.message, self.count = message, self.count + 1
            self._arrived.notify_all()

    def wait_for(self, predicate: Callable, timeout: float = 10.0):
        deadline = time.monotonic() + timeout
        with self._arrived:
            while self.message is None or not predicate(self.message):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"condition not met within {timeout} s: {self.message}")
                self._arrived.wait(left)
            return self.message


@pytest.fixture
def sim_client(make_node, tmp_path):
    """Starts the simulator (real-time factor 5) and returns a client node beside it."""
    world_file = tmp_path / "world.json"
    world_file.write_text(one_tree_world().model_dump_json())
    sim_node, client = make_node("sim"), make_node("client")
    config = SimConfig(world=str(world_file), real_time_factor=5.0,
                       state_file=str(tmp_path / "sim-state.json"))
    thread = threading.Thread(target=SimService(sim_node, config).run, name="sim-run")
    clock = Latest(client, client.keys.clock, Clock)
    thread.start()
    clock.wait_for(lambda m: True)
    yield client, clock
    sim_node.shutdown.set()
    thread.join(10)
    assert not thread.is_alive()


def test_clock_runs_at_the_configured_factor(sim_client) -> None:
    _, clock = sim_client
    first = clock.wait_for(lambda m: True)
    wall0 = time.monotonic()
    last = clock.wait_for(lambda m: m.sim_time >= first.sim_time + 5.0)
    factor = (last.sim_time - first.sim_time) / (time.monotonic() - wall0)
    # Loose on purpose: a loaded CI machine may lag; the pacing itself is unit-tested exactly.
    assert 2.5 < factor < 6.0
    assert last.real_time_factor == pytest.approx(5.0, rel=0.5)


def test_cmd_vel_moves_the_base_and_silence_stops_it(sim_client) -> None:
    client, _ = sim_client
    state = Latest(client, client.keys.base_truth, BaseState)
    start = state.wait_for(lambda m: True).pose
    deadline = time.monotonic() + 10
    while state.message.pose.x < start.x + 0.5 and time.monotonic() < deadline:
        client.publish(client.keys.cmd_vel, BaseCommand, twist=Twist2D(linear=0.8, angular=0.0))
        time.sleep(0.01)  # 20 commands per sim second: well inside the 0.5 s watchdog
    assert state.message.pose.x >= start.x + 0.5
    stopped = state.wait_for(lambda m: m.velocity.linear == 0.0)
    assert stopped.pose.y == pytest.approx(start.y, abs=1e-6)


def test_tf_carries_the_arm_chain_and_tf_static_the_fixed_joints(sim_client) -> None:
    client, _ = sim_client
    tf = Latest(client, client.keys.tf, FrameTransforms)
    tf_static = Latest(client, client.keys.tf_static, FrameTransforms)
    joints = Latest(client, client.keys.joint_states, JointState)
    joints.wait_for(lambda m: True)
    dynamic = {(t.parent_frame_id, t.child_frame_id): t
               for t in tf.wait_for(lambda m: True).transforms}
    assert {("odom", "base_link"), ("link5", "link6")} <= set(dynamic)
    assert ("map", "odom") not in dynamic  # the localiser's estimate, not the simulator's
    fixed = {(t.parent_frame_id, t.child_frame_id): t
             for t in tf_static.wait_for(lambda m: True).transforms}
    assert {("base_link", "link0"), ("link6", "tcp"), ("link6", "camera_link"),
            ("camera_link", description.CAMERA_OPTICAL_FRAME), ("base_link", "laser")} <= set(fixed)
    # the values, against ROBOT.md's figures: the arm on the top plate, the tcp 0.06 m out along
    # link6's z, and joints 4 and 5 (-0.6 and 0 rad stowed) turning their links about the origin
    _assert_transform(fixed["base_link", "link0"], (0.39, 0.0, 0.248), Rotation.identity())
    _assert_transform(fixed["link6", "tcp"], (0.0, 0.0, 0.06), Rotation.identity())
    q = dict(zip(joints.message.name, joints.message.position, strict=True))
    joint4 = Rotation.from_euler("xyz", [np.pi / 2, np.pi / 2, 0.0]) * Rotation.from_euler(
        "z", q["joint4"])
    joint5 = Rotation.from_euler("xyz", [-np.pi / 2, 0.0, np.pi / 2]) * Rotation.from_euler(
        "z", q["joint5"])
    assert q["joint4"] == pytest.approx(-0.6, abs=1e-3)
    _assert_transform(dynamic["link4", "link5"], (0.0, -0.114, 0.083), joint4)
    _assert_transform(dynamic["link5", "link6"], (-0.168, 0.0, 0.069), joint5)


def _assert_transform(transform, translation, rotation: Rotation) -> None:
    t, q = transform.translation, transform.rotation
    assert np.allclose([t.x, t.y, t.z], translation, atol=1e-6), transform
    got = Rotation.from_quat([q.x, q.y, q.z, q.w])
    assert (got.inv() * rotation).magnitude() < 1e-4, transform


def test_camera_capture_returns_decodable_images(sim_client) -> None:
    client, _ = sim_client
    published = Latest(client, client.keys.camera_image, CompressedImage)
    wait_for_queryable(client, client.keys.camera_capture)
    frame = client.request(client.keys.camera_capture, CameraRequest(), CameraFrame, timeout=10)
    assert decode_jpeg(frame.color_jpeg).shape == (480, 640, 3)
    assert frame.depth_png is not None
    depth = decode_depth_png(frame.depth_png)
    assert depth.shape == (480, 640) and depth.max() > 0.5  # the ground is in view
    assert frame.intrinsics.fx == 610.0 and frame.frame_id == description.CAMERA_OPTICAL_FRAME
    assert published.wait_for(lambda m: m.format == "jpeg").frame_id == frame.frame_id


def test_arm_goal_executes_and_a_cancel_stops_it(sim_client) -> None:
    client, _ = sim_client
    arm = ActionClient(client, client.keys.arm, ArmTrajectoryGoal, ArmTrajectoryFeedback,
                       ArmTrajectoryResult)
    wait_for_queryable(client, client.keys.arm.send_goal)
    with pytest.raises(GoalRejected, match="joint5"):
        arm.send_goal(_goal([0, 0, 0, 0, 0, 4.0]))

    done = arm.send_goal(_goal([0.0] * 6)).result(timeout=10)
    assert done.status is GoalStatus.SUCCEEDED and done.result.reached
    np.testing.assert_allclose(done.result.positions, 0.0, atol=1e-9)

    feedback: list[ArmTrajectoryFeedback] = []
    got_feedback = threading.Event()
    swing = _goal([3.0, 0, 0, 0, 0, 0], [-3.0, 0, 0, 0, 0, 0], [3.0, 0, 0, 0, 0, 0])
    handle = arm.send_goal(swing, lambda fb: (feedback.append(fb), got_feedback.set()))
    assert got_feedback.wait(5)
    assert handle.cancel().accepted
    canceled = handle.result(timeout=10)
    assert canceled.status is GoalStatus.CANCELED and not canceled.result.reached
    assert -3.0 < canceled.result.positions[0] < 3.0
    assert feedback[-1].progress < 1.0


def test_a_missed_grasp_says_only_that_the_gripper_is_empty(sim_client) -> None:
    client, _ = sim_client
    wait_for_queryable(client, client.keys.gripper)
    response = client.request(client.keys.gripper, GripperRequest(action="grasp"),
                              GripperResponse)
    assert not response.ok and not response.holding
    assert response.reason == "the gripper closed on nothing"  # no fruit id, no distance


def test_contacts_the_robot_cannot_sense_go_to_the_judge_alone(make_node, tmp_path) -> None:
    # a leaf on the stowed gripper from the start: a foliage contact, which no sensor feels
    world = one_tree_world()
    tree = world.trees[0]
    leafy = tree.model_copy(update={"foliage": [*tree.foliage,
                                                Leaf(center=(0.46, -1.69, 0.85), radius=0.1)]})
    world_file = tmp_path / "world.json"
    world_file.write_text(world.model_copy(update={"trees": [leafy]}).model_dump_json())
    sim_node, client = make_node("sim"), make_node("client")
    config = SimConfig(world=str(world_file), real_time_factor=5.0, state_file=None)
    judged = Latest(client, client.keys.contacts_truth, Contacts)
    sensed = Latest(client, client.keys.contacts, Contacts)
    clock = Latest(client, client.keys.clock, Clock)
    thread = threading.Thread(target=SimService(sim_node, config).run, name="sim-run")
    thread.start()
    try:
        seen = judged.wait_for(lambda m: True)
        assert {(c.body_a, c.kind) for c in seen.contacts} >= {("link6", "foliage")}
        clock.wait_for(lambda m: m.sim_time > seen.sim_time + 1.0)
        assert sensed.count == 0
    finally:
        sim_node.shutdown.set()
        thread.join(10)


def test_bad_requests_get_error_replies_and_the_clock_keeps_running(sim_client) -> None:
    client, clock = sim_client
    bad_json = {
        client.keys.camera_capture: '{"include_depth": "maybe"}',
        client.keys.gripper: '{"action": "squeeze"}',
        client.keys.arm.send_goal: '{"goal_id": "g1", "goal": {"points": []}}',
        client.keys.arm.cancel_goal: '{"goal_id": 5}',
        client.keys.arm.get_result: '[]',
    }
    for key, text in bad_json.items():
        wait_for_queryable(client, key)
        for payload in (b"\xff\x00garbage", text.encode()):
            replies = client.transport.query(key, payload, timeout=5.0)
            assert len(replies) == 1 and not replies[0].ok, (key, payload)
    with pytest.raises(RequestError, match="include_depth"):
        client.request(client.keys.camera_capture, RawRequest(bad_json[client.keys.camera_capture]),
                       CameraFrame)
    now = clock.wait_for(lambda m: True).sim_time
    clock.wait_for(lambda m: m.sim_time > now + 1.0)


def test_the_service_process_announces_publishes_and_stops_on_sigint(make_node, zenoh_endpoint,
                                                                    tmp_path) -> None:
    world_file = tmp_path / "world.json"
    world_file.write_text(one_tree_world().model_dump_json())
    client = make_node("client")
    clock = Latest(client, client.keys.clock, Clock)
    alive = threading.Event()
    client.transport.watch_liveliness(client.keys.alive("sim"), lambda _, up: up and alive.set())
    state_file = tmp_path / "sim-state.json"
    process = _start_service(zenoh_endpoint, {"world": str(world_file), "real_time_factor": 5,
                                              "state_file": str(state_file)})
    try:
        assert alive.wait(30)
        clock.wait_for(lambda m: m.sim_time > 1.0, timeout=30)
        assert state_file.exists()
    finally:
        process.send_signal(signal.SIGINT)
        code = process.wait(30)
    assert code == 0
    assert not state_file.exists()  # a clean stop: the next start is a fresh one


def test_a_simulator_killed_and_restarted_puts_the_robot_back(make_node, zenoh_endpoint,
                                                              tmp_path) -> None:
    """kill -9 mid-mission, then the same command again (as the supervisor restarts it)."""
    world_file = tmp_path / "world.json"
    world_file.write_text(one_tree_world().model_dump_json())
    state_file = tmp_path / "sim-state-{robot}.json"
    config = {"world": str(world_file), "real_time_factor": 5, "state_file": str(state_file)}
    client = make_node("client")
    state = Latest(client, client.keys.base_truth, BaseState)
    clock = Latest(client, client.keys.clock, Clock)
    process = _start_service(zenoh_endpoint, config)
    try:
        start = state.wait_for(lambda m: True, timeout=30).pose
        deadline = time.monotonic() + 20
        while (abs(state.message.pose.yaw - start.yaw) < 0.5 or state.message.pose.x < start.x + 0.3
               ) and time.monotonic() < deadline:  # turn left while driving: x, y and yaw change
            client.publish(client.keys.cmd_vel, BaseCommand, twist=Twist2D(linear=0.6, angular=0.6))
            time.sleep(0.01)
        stopped = state.wait_for(lambda m: m.velocity.linear == 0.0 and m.velocity.angular == 0.0)
        # a few writes later (every 0.5 sim s, 0.1 s of wall time at 5x)
        before = state.wait_for(lambda m: m.sim_time > stopped.sim_time + 2.0)
        last_time = clock.wait_for(lambda m: True).sim_time
        assert before.pose.x > start.x + 0.3 and abs(before.pose.yaw - start.yaw) > 0.5
    finally:
        process.kill()
        process.wait(30)
    written = tmp_path / "sim-state-test.json"
    assert written.exists(), "kill -9 must leave the state file"

    clocks_after = Latest(client, client.keys.clock, Clock)
    after_state = Latest(client, client.keys.base_truth, BaseState)
    process = _start_service(zenoh_endpoint, config)
    try:
        after = after_state.wait_for(lambda m: True, timeout=30)
        first_clock = clocks_after.wait_for(lambda m: True)
    finally:
        process.send_signal(signal.SIGINT)
        code = process.wait(30)
    assert code == 0
    assert after.pose.x == pytest.approx(before.pose.x, abs=0.003)
    assert after.pose.y == pytest.approx(before.pose.y, abs=0.003)
    assert after.pose.yaw == pytest.approx(before.pose.yaw, abs=0.003)
    assert first_clock.sim_time >= last_time  # the clock went on: navigation's timeouts hold
    assert not written.exists()  # the clean stop deleted it


def test_the_service_process_refuses_a_missing_world(zenoh_endpoint, tmp_path) -> None:
    process = _start_service(zenoh_endpoint, {"world": str(tmp_path / "missing.json")})
    assert process.wait(timeout=30) == 2
    assert "missing.json" in (tmp_path / "missing.log").read_text()


def _start_service(endpoint: str, config: dict) -> subprocess.Popen:
    """The simulator service as a process; its log goes to a file beside the world (a pipe
    nobody reads fills, and a service writing to it blocks: a restart test hung on it once)."""
    log = Path(config["world"]).with_suffix(".log").open("a")
    return subprocess.Popen(
        [sys.executable, "-m", "services.sim", "--robot", "test", "--connect", endpoint,
         "--config-json", json.dumps(config)],
        cwd=Path(__file__).resolve().parents[2], stdout=subprocess.DEVNULL, stderr=log,
        text=True)


def _goal(*points: list[float]) -> ArmTrajectoryGoal:
    return ArmTrajectoryGoal(points=[TrajectoryPoint(positions=list(p)) for p in points])
