"""The mission executor survives a navigation or simulator restart mid-stop, and refuses a tour
at once when a service it needs is down (in-memory fabric, a scripted navigation server)."""

from __future__ import annotations

import pytest

from fabric.action import Aborted, ActionClient, ActionServer, GoalRejected, ServerGoal
from fabric.memory import MemoryTransport
from fabric.node import Node
from schemas.action import GoalStatus
from schemas.geometry import Twist2D
from schemas.mission import MissionFeedback, MissionGoal, MissionResult
from schemas.navigation import (
    SIM_RESTARTED,
    NavigateFeedback,
    NavigateGoal,
    NavigateResult,
)
from schemas.sim import BaseState
from services.control.config import ControlConfig
from services.control.node import ControlService
from services.sim.worldgen import generate_world


class ScriptedNavigation:
    """Aborts the first `failures` goals with `reason`, then drives the base to the target."""

    def __init__(self, node: Node, failures: int, reason: str) -> None:
        self._node, self._failures, self._reason = node, failures, reason
        self.goals = 0
        self._server = ActionServer(node, node.keys.navigate, NavigateGoal, NavigateFeedback,
                                    NavigateResult, self._execute)

    def _execute(self, goal: ServerGoal[NavigateGoal, NavigateFeedback]) -> NavigateResult:
        self.goals += 1
        if self.goals <= self._failures:
            raise Aborted(self._reason)
        target = goal.goal.target
        self._node.publish(self._node.keys.base_state, BaseState, sim_time=1.0, pose=target,
                           velocity=Twist2D(linear=0.0, angular=0.0))
        return NavigateResult(reached=True, final_pose=target, position_error_m=0.0,
                              yaw_error_deg=0.0, path_length_m=1.0, sim_seconds=1.0)


@pytest.fixture
def fleet(tmp_path):
    world = tmp_path / "w.json"
    world.write_text(generate_world(2).model_dump_json())
    transport = MemoryTransport()
    sim, navigation = Node("sim", "r", transport), Node("navigation", "r", transport)
    control = ControlService(Node("control", "r", transport),
                             ControlConfig(world=str(world), look_at_stops=False,
                                           service_return_timeout_s=2.0))
    start = generate_world(2).robot_start
    sim.publish(sim.keys.base_state, BaseState, sim_time=0.0, pose=start,
                velocity=Twist2D(linear=0.0, angular=0.0))
    client = ActionClient(Node("cli", "r", transport), sim.keys.mission, MissionGoal,
                          MissionFeedback, MissionResult)
    yield sim, navigation, control, client
    transport.close()


def _tour(client: ActionClient, trees: list[str]) -> MissionResult:
    handle = client.send_goal(MissionGoal(tree_ids=trees), lambda _: None, timeout=5.0)
    assert handle.wait(30.0)
    outcome = handle.result(timeout=5.0)
    assert outcome.status is GoalStatus.SUCCEEDED, outcome.reason
    return outcome.result


@pytest.mark.parametrize("reason", [f"{SIM_RESTARTED}: its clock went back from 30 s to 0.4 s",
                                    "lost the action server: unknown goal g1"])
def test_a_stop_whose_navigation_goal_was_lost_to_a_restart_is_sent_again(fleet, reason) -> None:
    sim, navigation, _, client = fleet
    sim.announce()
    navigation.announce()
    scripted = ScriptedNavigation(navigation, failures=1, reason=reason)
    result = _tour(client, ["tree1", "tree2"])
    assert [s.reached for s in result.stops] == [True, True], result.stops
    assert scripted.goals == 3  # one lost, sent again, then the second stop


def test_retries_are_bounded(fleet) -> None:
    sim, navigation, _, client = fleet
    sim.announce()
    navigation.announce()
    scripted = ScriptedNavigation(navigation, failures=10, reason=f"{SIM_RESTARTED}: again")
    result = _tour(client, ["tree1"])
    assert not result.stops[0].reached and result.stops[0].reason.startswith(SIM_RESTARTED)
    assert scripted.goals == 4  # the goal and the three retries of ControlConfig's default


def test_other_aborts_are_not_retried(fleet) -> None:
    sim, navigation, _, client = fleet
    sim.announce()
    navigation.announce()
    scripted = ScriptedNavigation(navigation, failures=1, reason="no path to the goal")
    result = _tour(client, ["tree1"])
    assert not result.stops[0].reached and scripted.goals == 1


def test_a_tour_is_refused_at_once_naming_the_service_that_is_down(fleet) -> None:
    sim, _, _, client = fleet
    sim.announce()  # navigation never announced: failed, or not started
    with pytest.raises(GoalRejected, match="navigation not running"):
        client.send_goal(MissionGoal(tree_ids=["tree1"]), lambda _: None, timeout=5.0)
