"""The mission executor survives a navigation or simulator restart mid-stop, and refuses a tour
at once when a service it needs is down (in-memory fabric, a scripted navigation server)."""

from __future__ import annotations

import pytest

from fabric.action import Aborted, ActionClient, ActionServer, GoalRejected, ServerGoal
from fabric.memory import MemoryTransport
from fabric.node import Node, Rejected
from schemas.action import GoalStatus
from schemas.failure import FailureCode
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
    """Refuses the first `refusals` goals with `reason` and `code`, aborts the next `failures`
    with them, then drives the base to the target."""

    def __init__(self, node: Node, failures: int, reason: str, code: FailureCode | None,
                 refusals: int = 0) -> None:
        self._node, self._failures, self._reason, self._code = node, failures, reason, code
        self._refusals = refusals
        self.goals = 0
        self._server = ActionServer(node, node.keys.navigate, NavigateGoal, NavigateFeedback,
                                    NavigateResult, self._execute, validate=self._validate)

    def _validate(self, _: NavigateGoal) -> None:
        if self._refusals > 0:
            self._refusals -= 1
            raise Rejected(self._reason, self._code)

    def _execute(self, goal: ServerGoal[NavigateGoal, NavigateFeedback]) -> NavigateResult:
        self.goals += 1
        if self.goals <= self._failures:
            raise Aborted(self._reason, self._code)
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


@pytest.mark.parametrize(("reason", "code"), [
    (f"{SIM_RESTARTED}: its clock went back from 30 s to 0.4 s", FailureCode.SIM_RESTARTED),
    ("lost the action server: unknown goal g1", FailureCode.SERVER_LOST),
    ("no base state for 2.0 s", FailureCode.NO_BASE_STATE),
    ("navigation/_action/send_goal: no reply within 5.0 s", FailureCode.NO_REPLY)])
def test_a_stop_whose_navigation_goal_was_lost_to_a_restart_is_sent_again(fleet, reason,
                                                                          code) -> None:
    sim, navigation, _, client = fleet
    sim.announce()
    navigation.announce()
    scripted = ScriptedNavigation(navigation, failures=1, reason=reason, code=code)
    result = _tour(client, ["tree1", "tree2"])
    assert [s.reached for s in result.stops] == [True, True], result.stops
    assert scripted.goals == 3  # one lost, sent again, then the second stop


@pytest.mark.parametrize(("code", "sent_again"), [(FailureCode.NO_BASE_STATE, True),
                                                  (FailureCode.INVALID_GOAL, False)])
def test_a_goal_refused_for_want_of_a_base_state_is_sent_again(fleet, code, sent_again) -> None:
    """As a restarted navigation refuses goals until the simulator's first base state."""
    sim, navigation, _, client = fleet
    sim.announce()
    navigation.announce()
    scripted = ScriptedNavigation(navigation, failures=0, code=code, refusals=1,
                                  reason="no base state received yet on "
                                         "orchard/r/localise/base_state")
    stop = _tour(client, ["tree1"]).stops[0]
    assert stop.reached is sent_again and scripted.goals == int(sent_again)
    if not sent_again:
        assert stop.code is code
        assert stop.reason.startswith("navigation rejected the goal: no base state")


def test_retries_are_bounded(fleet) -> None:
    sim, navigation, _, client = fleet
    sim.announce()
    navigation.announce()
    scripted = ScriptedNavigation(navigation, failures=10, reason=f"{SIM_RESTARTED}: again",
                                  code=FailureCode.SIM_RESTARTED)
    result = _tour(client, ["tree1"])
    assert not result.stops[0].reached and result.stops[0].reason.startswith(SIM_RESTARTED)
    assert result.stops[0].code is FailureCode.SIM_RESTARTED  # the report carries it on
    assert scripted.goals == 4  # the goal and the three retries of ControlConfig's default


@pytest.mark.parametrize(("reason", "code"), [
    ("no path to the goal", FailureCode.NOT_REACHABLE),
    ("timed out after 240 sim s, 0.50 m from the goal", FailureCode.TIMEOUT),
    # the code decides, not the words: a restart's text without its code is not one
    (f"{SIM_RESTARTED}: lost the action server, no reply", None)])
def test_other_aborts_are_not_retried(fleet, reason, code) -> None:
    sim, navigation, _, client = fleet
    sim.announce()
    navigation.announce()
    scripted = ScriptedNavigation(navigation, failures=1, reason=reason, code=code)
    result = _tour(client, ["tree1"])
    assert not result.stops[0].reached and scripted.goals == 1
    assert result.stops[0].reason == reason and result.stops[0].code is code


def test_a_tour_is_refused_at_once_naming_the_service_that_is_down(fleet) -> None:
    sim, _, _, client = fleet
    sim.announce()  # navigation never announced: failed, or not started
    with pytest.raises(GoalRejected, match="navigation not running"):
        client.send_goal(MissionGoal(tree_ids=["tree1"]), lambda _: None, timeout=5.0)
