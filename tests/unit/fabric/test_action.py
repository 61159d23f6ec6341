"""The action pattern against the in-memory transport: accept, reject, feedback, cancel, result."""

from __future__ import annotations

import threading
import time

import pytest

from fabric.action import Aborted, ActionClient, ActionServer, GoalRejected
from fabric.codec import encode
from fabric.memory import MemoryBus, MemoryTransport, key_matches
from fabric.node import Node, Rejected, error_text
from schemas.action import ActionStatus, GoalStatus
from schemas.failure import FailureCode
from schemas.geometry import Pose2D
from schemas.mission import MissionFeedback, MissionGoal, MissionResult, StopReport


@pytest.fixture
def nodes() -> tuple[Node, Node]:
    bus = MemoryBus()
    return Node("server", "r1", MemoryTransport(bus)), Node("client", "r1", MemoryTransport(bus))


def _result(stops: int = 1) -> MissionResult:
    report = StopReport(tree_id="t1", target=Pose2D(x=0, y=0, yaw=0), reached=True,
                        position_error_m=0.01, yaw_error_deg=0.5, sim_seconds=1.0)
    return MissionResult(stops=[report] * stops, sim_seconds=1.0, wall_seconds=0.2)


def _pair(nodes, execute, validate=None):
    server_node, client_node = nodes
    server = ActionServer(server_node, server_node.keys.mission, MissionGoal, MissionFeedback,
                          MissionResult, execute, validate=validate)
    client = ActionClient(client_node, client_node.keys.mission, MissionGoal, MissionFeedback,
                          MissionResult)
    return server, client


def test_goal_succeeds_with_feedback_in_order(nodes) -> None:
    def execute(goal):
        for i in range(3):
            goal.publish_feedback(MissionFeedback(stop_index=i, stop_count=3, tree_id="t1",
                                                  phase="driving"))
        return _result(3)

    _, client = _pair(nodes, execute)
    seen: list[int] = []
    handle = client.send_goal(MissionGoal(), lambda fb: seen.append(fb.stop_index))
    result = handle.result(timeout=5)
    assert result.status is GoalStatus.SUCCEEDED and len(result.result.stops) == 3
    assert seen == [0, 1, 2]


def test_validator_rejects_with_reason(nodes) -> None:
    _, client = _pair(nodes, lambda g: _result(), validate=lambda g: "no such tree")
    with pytest.raises(GoalRejected, match="no such tree") as rejected:
        client.send_goal(MissionGoal(tree_ids=["x"]))
    assert rejected.value.code is FailureCode.INVALID_GOAL


def test_a_validator_that_raises_rejects_with_its_code(nodes) -> None:
    def validate(goal):
        raise Rejected("no base state received yet", FailureCode.NO_BASE_STATE)

    _, client = _pair(nodes, lambda g: _result(), validate=validate)
    with pytest.raises(GoalRejected, match="no base state received yet") as rejected:
        client.send_goal(MissionGoal())
    assert rejected.value.code is FailureCode.NO_BASE_STATE


def test_a_goal_nobody_serves_is_rejected_as_no_reply(nodes) -> None:
    client = ActionClient(nodes[1], nodes[1].keys.mission, MissionGoal, MissionFeedback,
                          MissionResult)
    with pytest.raises(GoalRejected, match="no reply") as rejected:
        client.send_goal(MissionGoal(), timeout=0.2)
    assert rejected.value.code is FailureCode.NO_REPLY


def test_second_goal_while_busy_is_rejected_and_cancel_is_honoured(nodes) -> None:
    started, release = threading.Event(), threading.Event()

    def execute(goal):
        started.set()
        release.wait(5)
        return _result()

    _, client = _pair(nodes, execute)
    handle = client.send_goal(MissionGoal())
    assert started.wait(5)
    with pytest.raises(GoalRejected, match="busy") as rejected:
        client.send_goal(MissionGoal())
    assert rejected.value.code is FailureCode.BUSY
    assert handle.cancel().accepted
    assert not client._cancel("unknown-goal", 1).accepted
    release.set()
    assert handle.result(timeout=5).status is GoalStatus.CANCELED


def test_aborted_and_crashing_executors_report_the_reason(nodes) -> None:
    def execute(goal):
        if goal.goal.tree_ids == ["boom"]:
            raise ZeroDivisionError("division by zero")
        raise Aborted("navigation failed at tree2", FailureCode.NOT_REACHABLE)

    _, client = _pair(nodes, execute)
    result = client.send_goal(MissionGoal()).result(timeout=5)
    assert result.status is GoalStatus.ABORTED and "tree2" in result.reason
    assert result.code is FailureCode.NOT_REACHABLE
    result = client.send_goal(MissionGoal(tree_ids=["boom"])).result(timeout=5)
    assert result.status is GoalStatus.ABORTED and "internal error" in result.reason
    assert result.code is FailureCode.INTERNAL


def test_status_is_published_on_every_transition(nodes) -> None:
    _server_node, client_node = nodes
    statuses: list[list[str]] = []
    client_node.subscribe(client_node.keys.mission.status, ActionStatus,
                          lambda m: statuses.append([g.status.value for g in m.goals]))
    _, client = _pair(nodes, lambda g: _result())
    client.send_goal(MissionGoal()).result(timeout=5)
    assert [s[-1] for s in statuses] == ["accepted", "executing", "succeeded"]


def test_late_client_fetches_result_by_query(nodes) -> None:
    _server_node, client_node = nodes
    _, client = _pair(nodes, lambda g: _result())
    handle = client.send_goal(MissionGoal())
    handle.result(timeout=5)
    from schemas.action import ActionResult, ResultRequest

    request = ResultRequest(header=client_node.header("x"), goal_id=handle.goal_id)
    fetched = client_node.request(client_node.keys.mission.get_result, request,
                                  ActionResult[MissionResult])
    assert fetched.status is GoalStatus.SUCCEEDED


@pytest.mark.parametrize("payload", [b"\x00\xff", b"[]", b'{"goal_id": ""}', b"{}"])
def test_garbage_on_every_action_queryable_gets_an_error_reply(nodes, payload: bytes) -> None:
    server_node, client_node = nodes
    _pair(nodes, lambda g: _result())
    for key in server_node.keys.mission.queryables:
        replies = client_node.transport.query(key, payload, timeout=1)
        assert len(replies) == 1 and not replies[0].ok
        assert error_text(replies[0].payload)
    assert server_node.bad_messages == 3


def test_key_matching_follows_zenoh_wildcards() -> None:
    assert key_matches("orchard/**", "orchard/r1/sim/clock")
    assert key_matches("orchard/*/sim/clock", "orchard/r1/sim/clock")
    assert not key_matches("orchard/*/sim", "orchard/r1/sim/clock")
    assert encode(Pose2D(x=1, y=2, yaw=0)) == b'{"x":1.0,"y":2.0,"yaw":0.0}'


def test_next_goal_sent_from_the_result_callback_is_accepted(nodes) -> None:
    """A client that chains goals must never be told the server is still busy."""
    _, client = _pair(nodes, lambda g: _result())
    for _ in range(20):
        assert client.send_goal(MissionGoal()).result(timeout=5).status is GoalStatus.SUCCEEDED


def test_a_goal_whose_server_dies_ends_aborted_instead_of_hanging(nodes, monkeypatch) -> None:
    import fabric.action

    monkeypatch.setattr(fabric.action, "_FETCH_PERIOD_S", 0.01)
    server_node, _ = nodes
    release = threading.Event()
    _, client = _pair(nodes, lambda g: (release.wait(5), _result())[1])
    handle = client.send_goal(MissionGoal())
    assert not handle.wait(0.05)  # still running: get_result says so, and the wait goes on
    server_node.close()  # the server's process died: nothing answers any more
    result = handle.result(timeout=5, poll=0.02)
    release.set()
    assert result.status is GoalStatus.ABORTED and "lost the action server" in result.reason
    assert result.code is FailureCode.SERVER_LOST


def test_a_goal_whose_server_restarted_and_forgot_it_ends_aborted_at_once(monkeypatch) -> None:
    import fabric.action

    monkeypatch.setattr(fabric.action, "_FETCH_PERIOD_S", 0.01)
    bus, release = MemoryBus(), threading.Event()
    old = Node("server", "r1", MemoryTransport(bus))
    _, client = _pair((old, Node("client", "r1", MemoryTransport(bus))),
                      lambda g: (release.wait(5), _result())[1])
    handle = client.send_goal(MissionGoal())
    old.close()
    _pair((Node("server", "r1", MemoryTransport(bus)), Node("other", "r1", MemoryTransport(bus))),
          lambda g: _result())  # the restarted server, which never heard of the goal
    result = handle.result(timeout=5, poll=0.02)
    release.set()
    assert result.code is FailureCode.SERVER_LOST and "unknown goal" in result.reason
    assert handle._unanswered == 1  # the first answer said so: no waiting for two more


def test_the_servers_liveliness_token_going_ends_its_goals_at_once() -> None:
    bus = MemoryBus()  # the mission is control's action: its server is the control service
    server_node = Node("control", "r1", MemoryTransport(bus))
    server_node.announce()
    release = threading.Event()
    _, client = _pair((server_node, Node("client", "r1", MemoryTransport(bus))),
                      lambda g: (release.wait(5), _result())[1])
    handle = client.send_goal(MissionGoal())
    started = time.monotonic()
    server_node.close()  # its token goes with it, as after a SIGKILL (TCP close)
    result = handle.result(timeout=5, poll=0.02)
    release.set()
    assert time.monotonic() - started < 1.0  # not after the unanswered result fetches (~6 s)
    assert result.status is GoalStatus.ABORTED
    assert result.reason == f"lost the action server: {server_node.name} stopped"
    assert result.code is FailureCode.SERVER_LOST


def test_a_goal_another_client_sent_is_adopted_running_or_ended(nodes) -> None:
    release = threading.Event()
    _, sender = _pair(nodes, lambda goal: (release.wait(5), _result(2))[1])
    running = sender.send_goal(MissionGoal())
    adopter = ActionClient(nodes[1], nodes[1].keys.mission, MissionGoal, MissionFeedback,
                           MissionResult)  # as a restarted executor's client would be
    adopted = adopter.adopt(running.goal_id)
    assert not adopted.wait(0.3)  # still running: followed, not ended
    release.set()
    result = adopted.result(timeout=5)
    assert result.status is GoalStatus.SUCCEEDED and len(result.result.stops) == 2
    again = adopter.adopt(running.goal_id)  # ended before it was adopted: its result at once
    assert again.wait(0.0) and again.result(timeout=1).result == result.result
    unknown = adopter.adopt("0" * 32).result(timeout=5)
    assert unknown.status is GoalStatus.ABORTED and unknown.code is FailureCode.SERVER_LOST
