"""The fabric over real Zenoh on a free loopback port: pub/sub, queries, liveliness, actions."""

from __future__ import annotations

import threading

import pytest

from fabric.action import ActionClient, ActionServer, GoalRejected
from fabric.node import RequestError
from schemas.action import GoalStatus
from schemas.failure import FailureCode
from schemas.geometry import Pose2D, Twist2D
from schemas.navigation import NavigateFeedback, NavigateGoal, NavigateResult
from schemas.sim import BaseCommand, CameraRequest, GripperResponse
from tests.integration.probes import RawRequest, wait_for_queryable

pytestmark = pytest.mark.integration


def test_publish_reaches_subscriber_with_header(make_node) -> None:
    a, b = make_node("a"), make_node("b")
    got: list[BaseCommand] = []
    done = threading.Event()
    b.subscribe(a.keys.cmd_vel, BaseCommand, lambda m: (got.append(m), done.set()))
    for _ in range(50):  # the route takes a moment to establish
        a.publish(a.keys.cmd_vel, BaseCommand, twist=Twist2D(linear=0.5, angular=0.0))
        if done.wait(0.1):
            break
    assert got and got[0].twist.linear == 0.5 and got[0].header.source == "a"


def test_query_garbage_gets_error_reply_and_server_survives(make_node) -> None:
    server, client = make_node("server"), make_node("client")
    key = server.keys.gripper
    server.serve(key, CameraRequest, lambda req: GripperResponse(
        header=server.header(key), ok=True))
    wait_for_queryable(client, key)
    replies = client.transport.query(key, b"\xff\x00garbage", timeout=2.0)
    assert len(replies) == 1 and not replies[0].ok
    with pytest.raises(RequestError, match="include_depth"):
        client.request(key, RawRequest('{"include_depth": "maybe"}'), GripperResponse)
    ok = client.request(key, CameraRequest(), GripperResponse)
    assert ok.ok


def test_zenohs_timeout_reply_reaches_the_caller_as_a_code(make_node) -> None:
    """Zenoh ends a query that a queryable has not answered in time with an error of its own;
    the transport marks it, so a caller matches the code timeout, never Zenoh's bytes."""
    server, client = make_node("server"), make_node("client")
    key = server.keys.gripper
    slow, release = threading.Event(), threading.Event()

    def answer(_: CameraRequest) -> GripperResponse:
        if slow.is_set():
            release.wait(5)
        return GripperResponse(header=server.header(key), ok=True)

    server.serve(key, CameraRequest, answer)
    wait_for_queryable(client, key)
    slow.set()
    try:
        with pytest.raises(RequestError) as failed:
            client.request(key, CameraRequest(), GripperResponse, timeout=0.3)
    finally:
        release.set()
    assert failed.value.code is FailureCode.TIMEOUT
    with pytest.raises(RequestError) as refused:
        client.request(key, RawRequest('{"include_depth": "maybe"}'), GripperResponse)
    assert refused.value.code is FailureCode.BAD_REQUEST  # the ErrorReply's own code


def test_action_round_trip_with_feedback_and_cancel(make_node) -> None:
    server_node, client_node = make_node("navigation"), make_node("control")
    release = threading.Event()

    def execute(goal) -> NavigateResult:
        goal.publish_feedback(NavigateFeedback(pose=goal.goal.target, velocity=Twist2D(
            linear=0, angular=0), distance_remaining_m=1.0, phase="driving"))
        release.wait(5)
        return NavigateResult(reached=not goal.cancel_requested.is_set(),
                              final_pose=goal.goal.target, position_error_m=0.0,
                              yaw_error_deg=0.0, path_length_m=1.0, sim_seconds=1.0)

    ActionServer(server_node, server_node.keys.navigate, NavigateGoal, NavigateFeedback,
                 NavigateResult, execute,
                 validate=lambda g: "off the map" if g.target.x > 100 else None)
    client = ActionClient(client_node, client_node.keys.navigate, NavigateGoal,
                          NavigateFeedback, NavigateResult)
    wait_for_queryable(client_node, client_node.keys.navigate.send_goal)

    with pytest.raises(GoalRejected, match="off the map"):
        client.send_goal(NavigateGoal(target=Pose2D(x=500, y=0, yaw=0)))

    feedback: list[NavigateFeedback] = []
    handle = client.send_goal(NavigateGoal(target=Pose2D(x=1, y=2, yaw=0)), feedback.append)
    with pytest.raises(GoalRejected, match="busy"):
        client.send_goal(NavigateGoal(target=Pose2D(x=1, y=2, yaw=0)))
    assert handle.cancel().accepted
    release.set()
    result = handle.result(timeout=5)
    assert result.status is GoalStatus.CANCELED
    assert result.result is not None and not result.result.reached
