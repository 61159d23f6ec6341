"""The mission executor's start and its answers to bad goals, on the in-memory transport."""

from __future__ import annotations

import json
import threading
import time

import pytest

from fabric.codec import decode
from fabric.memory import MemoryTransport
from fabric.node import Node, error_text
from schemas.action import GoalResponse
from schemas.geometry import Twist2D
from schemas.sim import BaseState
from schemas.world import WorldFileError
from services.control import node as control_node
from services.control.config import ControlConfig
from services.control.node import ControlService
from services.sim.worldgen import generate_world


@pytest.fixture
def control(tmp_path):
    world = tmp_path / "w.json"
    world.write_text(generate_world(2).model_dump_json())
    transport = MemoryTransport()
    service = ControlService(Node("control", "r", transport), ControlConfig(world=str(world)))
    client = Node("cli", "r", transport)
    yield service, client
    client.close()
    transport.close()


def _send(client: Node, goal: dict):
    body = json.dumps({"header": {"stamp": {"sec": 0, "nsec": 0}, "source": "t", "sequence": 0},
                       "goal_id": "g1", "goal": goal}).encode()
    replies = client.transport.query(client.keys.mission.send_goal, body, 5.0)
    assert len(replies) == 1
    return replies[0]


def test_a_huge_list_of_unknown_trees_gets_a_small_answer(control) -> None:
    _, client = control
    goal = {"kind": "tour", "tree_ids": [f"unknown-tree-{i:06d}" for i in range(250_000)]}
    reply = _send(client, goal)  # 4.4 MB of ids
    assert len(reply.payload) < 4000
    assert not reply.ok and "tree_ids" in error_text(reply.payload)


def test_unknown_trees_are_named_a_few_at_most(control) -> None:
    _, client = control
    reply = _send(client, {"kind": "tour", "tree_ids": [f"t{i}" for i in range(900)]})
    response = decode(GoalResponse, reply.payload)
    assert not response.accepted and response.reason.startswith("unknown tree ids: t0, t1")
    assert "and 895 more" in response.reason and len(response.reason) < 500


def test_an_empty_tree_list_is_refused(control) -> None:
    _, client = control
    reply = _send(client, {"kind": "tour", "tree_ids": []})
    assert not reply.ok and "tree_ids: List should have at least 1 item" in \
        error_text(reply.payload)


def test_a_world_the_fleet_cannot_run_stops_the_service_at_start(tmp_path) -> None:
    data = json.loads(generate_world(2).model_dump_json())
    x, y = data["trees"][1]["trunk"]["position"]
    data["trees"][1]["nominal_stop"].update(x=x, y=y)
    world = tmp_path / "w.json"
    world.write_text(json.dumps(data))
    transport = MemoryTransport()
    with pytest.raises(WorldFileError, match=r"trees\.1\.nominal_stop: .* overlaps the trunk"):
        ControlService(Node("control", "r", transport), ControlConfig(world=str(world)))
    transport.close()


def _ready_after(control, monkeypatch, pose: bool) -> tuple[float, bool]:
    """How long `run` took to announce the executor, and whether it said it had no pose."""
    service, client = control
    monkeypatch.setattr(control_node, "POSE_WAIT_S", 0.6)
    announced = threading.Event()
    monkeypatch.setattr(service._node, "announce", announced.set)
    warned = []
    monkeypatch.setattr(control_node.log, "warning", lambda *a: warned.append(a[0]))
    if pose:
        client.publish(client.keys.base_state, BaseState, sim_time=0.0,
                       pose=generate_world(2).robot_start,
                       velocity=Twist2D(linear=0.0, angular=0.0))
    started = time.monotonic()
    threading.Thread(target=service.run, daemon=True).start()
    assert announced.wait(5.0)
    service._node.shutdown.set()
    return time.monotonic() - started, any("no base state" in w for w in warned)


def test_the_executor_is_ready_at_once_where_the_base_state_has_come(control,
                                                                     monkeypatch) -> None:
    waited, warned = _ready_after(control, monkeypatch, pose=True)
    assert waited < 0.5 and not warned


def test_the_executor_waits_a_while_for_a_base_state_then_says_it_is_ready_without(
        control, monkeypatch) -> None:
    waited, warned = _ready_after(control, monkeypatch, pose=False)
    assert waited >= 0.6 and warned
