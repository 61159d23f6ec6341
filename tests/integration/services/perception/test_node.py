"""The perception service on an in-memory fabric beside the real simulator service: it finds
the fruits in view, and reads nothing a robot would not have (nor imports it:
tests/unit/services/perception/test_imports.py)."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from fabric.action import ActionClient
from fabric.memory import MemoryBus, MemoryTransport
from fabric.node import Node, Rejected, RequestError
from schemas.action import GoalStatus
from schemas.geometry import Pose2D
from schemas.perception import FruitList, FruitQuery
from schemas.sim import (
    ArmTrajectoryFeedback,
    ArmTrajectoryGoal,
    ArmTrajectoryResult,
    JointState,
    TrajectoryPoint,
)
from services.perception.config import PerceptionConfig
from services.perception.detector.inference import Detection, Detector
from services.perception.node import PerceptionService
from services.sim.config import SimConfig
from services.sim.node import SimService
from tests.integration.test_perception_zenoh import FRUITS, LOOK_AHEAD
from tests.localiser import localiser_at_start
from tests.sim_worlds import one_tree_world
from tests.waiting import wait_for

pytestmark = pytest.mark.integration

class Recording(MemoryTransport):
    """A memory transport that notes every key it subscribes to, watches or queries."""

    def __init__(self, bus: MemoryBus) -> None:
        super().__init__(bus)
        self.read: list[str] = []

    def subscribe(self, key, callback):
        self.read.append(key)
        return super().subscribe(key, callback)

    def watch_liveliness(self, key, callback):
        self.read.append(key)
        return super().watch_liveliness(key, callback)

    def query(self, key, payload, timeout):
        self.read.append(key)
        return super().query(key, payload, timeout)


@pytest.fixture
def fleet(tmp_path):
    bus = MemoryBus()
    world = one_tree_world(fruits=FRUITS, start=Pose2D(x=2.0, y=-2.2, yaw=math.pi / 2))
    (tmp_path / "world.json").write_text(world.model_dump_json())
    sim_node = Node("sim", "test", MemoryTransport(bus))
    localise_node = Node("localise", "test", MemoryTransport(bus))
    localiser_at_start(localise_node, tmp_path / "world.json")
    sim = SimService(sim_node, SimConfig(world=str(tmp_path / "world.json"), state_file=None,
                                         real_time_factor=10.0))
    threading.Thread(target=sim.run, daemon=True).start()
    recording = Recording(bus)
    perception_node = Node("perception", "test", recording)
    perception = PerceptionService(perception_node, PerceptionConfig())
    threading.Thread(target=perception.run, daemon=True).start()
    client = Node("client", "test", MemoryTransport(bus))
    yield client, recording
    for node in (perception_node, sim_node, localise_node, client):
        node.shutdown.set()
        node.close()


def _fruits(client: Node, **query) -> FruitList:
    deadline = time.monotonic() + 20
    while True:  # until the simulator's first states are in
        try:
            return client.request(client.keys.fruits, FruitQuery(**query), FruitList, 10)
        except RequestError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def test_fruits_in_view_are_found_from_images_and_joint_states_alone(fleet) -> None:
    client, recording = fleet
    _fruits(client)
    joints: list[JointState] = []
    client.subscribe(client.keys.joint_states, JointState, joints.append)
    arm = ActionClient(client, client.keys.arm, ArmTrajectoryGoal, ArmTrajectoryFeedback,
                       ArmTrajectoryResult)
    goal = ArmTrajectoryGoal(points=[TrajectoryPoint(positions=list(LOOK_AHEAD))])
    assert arm.send_goal(goal).result(timeout=30).status is GoalStatus.SUCCEEDED
    wait_for(lambda: joints and np.allclose(joints[-1].position, LOOK_AHEAD, atol=1e-3),
             timeout=10, what="the joint states of the new pose")
    reply = _fruits(client, forget=True)
    found = np.array([[f.position_map.x, f.position_map.y, f.position_map.z]
                      for f in reply.fruits])
    assert len(found) == len(FRUITS)
    for fruit in FRUITS:
        assert np.min(np.linalg.norm(found - np.array(fruit.position), axis=1)) < 0.03
    for fruit in reply.fruits:  # base_link at (2.0, -2.2) facing +y: x = y_map + 2.2, y = 2 - x_map
        assert fruit.position_base.x == pytest.approx(fruit.position_map.y + 2.2, abs=0.02)
        assert fruit.position_base.y == pytest.approx(2.0 - fruit.position_map.x, abs=0.02)
    assert recording.read, "the recording transport saw nothing"
    assert not [k for k in recording.read if "evaluation" in k or "calibration" in k]


def _look_ahead(client: Node) -> None:
    arm = ActionClient(client, client.keys.arm, ArmTrajectoryGoal, ArmTrajectoryFeedback,
                       ArmTrajectoryResult)
    goal = ArmTrajectoryGoal(points=[TrajectoryPoint(positions=list(LOOK_AHEAD))])
    assert arm.send_goal(goal).result(timeout=30).status is GoalStatus.SUCCEEDED
    time.sleep(0.3)  # the joint states of the new pose are in


def test_deferred_queries_fuse_the_same_fruits_as_waited_ones(fleet) -> None:
    client, _ = fleet
    _fruits(client)
    _look_ahead(client)
    waited = [_fruits(client, forget=True), _fruits(client)]
    first = _fruits(client, forget=True, defer=True)
    assert first.pending and first.fruits == [] and first.detections == 0
    _fruits(client, defer=True)
    flushed = _fruits(client, capture=False)
    assert not flushed.pending and flushed.image_stamp != first.image_stamp
    # ids go on counting after a forget, and each render draws its own depth noise
    assert [f.views for f in flushed.fruits] == [f.views for f in waited[-1].fruits]
    for got, want in zip(flushed.fruits, waited[-1].fruits, strict=True):
        assert got.position_map.x == pytest.approx(want.position_map.x, abs=0.003)
        assert got.position_map.z == pytest.approx(want.position_map.z, abs=0.003)
    assert len(flushed.fruits) == len(FRUITS)
    again = _fruits(client, capture=False)  # no image taken: the same fruits again
    assert again.image_stamp == flushed.image_stamp and again.fruits == flushed.fruits


def test_a_deferred_image_that_cannot_be_fused_is_told_to_the_next_query(fleet,
                                                                         monkeypatch) -> None:
    client, _ = fleet
    _fruits(client)
    service_fuse = PerceptionService._fuse

    def broken(self, job, detector):
        raise Rejected("the frame is unreadable")

    monkeypatch.setattr(PerceptionService, "_fuse", broken)
    assert _fruits(client, defer=True).pending
    with pytest.raises(RequestError, match=r"deferred image could not be fused.*unreadable"):
        client.request(client.keys.fruits, FruitQuery(capture=False), FruitList, 10)
    monkeypatch.setattr(PerceptionService, "_fuse", service_fuse)
    assert _fruits(client).fruits is not None  # and the service goes on


def test_weak_detections_report_a_fruit_once_their_views_together_are_sure(fleet,
                                                                          monkeypatch) -> None:
    client, _ = fleet
    _fruits(client)
    _look_ahead(client)
    detect = Detector.detect

    def half_hidden(self, rgb, min_score=None):
        # every fruit as a fruit half behind leaves scores: 0.4, under the 0.5 threshold
        return [Detection(d.box, 0.4) for d in detect(self, rgb, min_score)]

    monkeypatch.setattr(Detector, "detect", half_hidden)
    assert _fruits(client, forget=True).fruits == []  # one view: 0.4, not yet sure
    twice = _fruits(client)  # two: 1 - 0.6 * 0.6 = 0.64
    assert len(twice.fruits) == len(FRUITS)
    assert all(f.confidence == pytest.approx(0.64) for f in twice.fruits)


def test_a_deferred_image_is_detected_on_the_threads_set_for_it(fleet, monkeypatch) -> None:
    """Deferred, the detection runs while the simulator moves the arm on: it gets its own,
    fewer threads; a waited one all the service's."""
    threads: list[int] = []
    detect = Detector.detect

    def noted(self, rgb, min_score=None):
        threads.append(self.session.get_session_options().intra_op_num_threads)
        return detect(self, rgb, min_score)

    monkeypatch.setattr(Detector, "detect", noted)
    client, _ = fleet
    _fruits(client)
    _fruits(client, defer=True)
    _fruits(client, capture=False)  # the deferred image fused before this answer
    config = PerceptionConfig()
    assert threads == [config.threads, config.deferred_threads]
    assert config.threads != config.deferred_threads
