"""A stop is judged, and its harvest begun, from the base state navigation ended the goal on,
even when that state reaches the executor after navigation's result (unpaced, a few ms late is
decimetres away); in-memory fabric, scripted services."""

from __future__ import annotations

import threading

import pytest

from fabric.action import ActionServer, ServerGoal
from fabric.node import Node
from schemas.geometry import Pose2D, Twist2D
from schemas.mission import MissionGoal
from schemas.navigation import NavigateFeedback, NavigateGoal, NavigateResult
from schemas.sim import BaseState
from tests.unit.services.control import test_stations

STILL = Twist2D(linear=0.0, angular=0.0)


class LateStateNavigation:
    """Drives to the target; the state it ends on is published 0.3 s after its result."""

    def __init__(self, node: Node, *_, **__) -> None:
        self._node, self._time = node, 1.0
        self.settled: list[float] = []
        self._server = ActionServer(node, node.keys.navigate, NavigateGoal, NavigateFeedback,
                                    NavigateResult, self._execute)

    def _state(self, sim_time: float, pose: Pose2D) -> None:
        self._node.publish(self._node.keys.base_state, BaseState, sim_time=sim_time, pose=pose,
                           velocity=STILL)

    def _execute(self, goal: ServerGoal[NavigateGoal, NavigateFeedback]) -> NavigateResult:
        target = goal.goal.target
        turning = Pose2D(x=target.x - 0.3, y=target.y, yaw=target.yaw + 0.4)
        self._state(self._time, turning)  # the last turn's state, on time
        settled = self._time = self._time + 1.0
        self.settled.append(settled)
        threading.Timer(0.3, self._state, (settled, target)).start()
        return NavigateResult(reached=True, final_pose=target, position_error_m=0.0,
                              yaw_error_deg=0.0, path_length_m=1.0, sim_seconds=1.0,
                              sim_time=settled)


@pytest.fixture
def late(tmp_path, monkeypatch):
    made = []

    def navigation(node, *args, **kwargs):
        made.append(LateStateNavigation(node))
        return made[-1]

    monkeypatch.setattr(test_stations, "ScriptedNavigation", navigation)
    client, harvest, transport = test_stations.start_fleet(tmp_path)
    yield client, harvest, made[0]
    transport.close()


def test_the_stop_is_judged_and_harvested_from_the_state_navigation_ended_on(late) -> None:
    client, harvest, navigation = late
    result = test_stations._run(client, MissionGoal(kind="harvest", system="basic",
                                                    tree_ids=["tree1"]))
    stop = result.stops[0]
    assert stop.reached and stop.position_error_m == 0.0 and stop.yaw_error_deg == 0.0
    assert harvest.goals[0].base_after_sim_s == navigation.settled[0]

