"""The mission executor's start and its answers to bad goals, on the in-memory transport."""

from __future__ import annotations

import json

import pytest

from fabric.codec import decode
from fabric.memory import MemoryTransport
from fabric.node import Node, error_text
from schemas.action import GoalResponse
from schemas.world import WorldFileError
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
