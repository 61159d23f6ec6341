"""A goal whose simulator restarts under it ends at once, saying so, instead of following a plan
made for the old simulator's robot."""

from __future__ import annotations

import math
import threading

import pytest

from fabric.action import ActionClient
from fabric.node import Node
from schemas.action import GoalStatus
from schemas.failure import FailureCode
from schemas.geometry import Pose2D, Twist2D
from schemas.navigation import SIM_RESTARTED, NavigateFeedback, NavigateGoal, NavigateResult
from schemas.sim import BaseState
from tests.unit.services.navigation.test_node import BASE, navigation
from tests.waiting import wait_for

GOAL = NavigateGoal(target=Pose2D(x=3.5, y=-1.3, yaw=math.pi / 2))


class StandingBase:
    """Base states at 25 Hz of sim time from `sim`, the clock jumping back on request."""

    def __init__(self, sim: Node) -> None:
        self._sim, self.sim_time, self.steps = sim, 30.0, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.01):
            self.sim_time += 0.04
            self.steps += 1
            self._sim.publish(self._sim.keys.base_state, BaseState, sim_time=self.sim_time,
                              pose=BASE, velocity=Twist2D(linear=0.0, angular=0.0))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)


@pytest.fixture
def driving(tmp_path):
    service, _, sim = navigation(tmp_path)  # the service lives as long as this fixture
    token = sim.transport.declare_token(sim.keys.alive("sim"))
    base = StandingBase(sim)
    wait_for(lambda: base.steps > 2)
    client = ActionClient(Node("control", "r", sim.transport), sim.keys.navigate, NavigateGoal,
                          NavigateFeedback, NavigateResult)
    handle = client.send_goal(GOAL, lambda _: None, timeout=5.0)
    wait_for(lambda: base.steps > 20, what="the goal under way")
    yield sim, base, token, handle
    base.close()
    del service


def test_a_new_simulator_token_ends_the_goal(driving) -> None:
    sim, _, token, handle = driving
    token.close()
    sim.transport.declare_token(sim.keys.alive("sim"))
    assert handle.wait(5.0)
    outcome = handle.result(timeout=2.0)
    assert outcome.status is GoalStatus.ABORTED
    assert outcome.reason.startswith(f"{SIM_RESTARTED}: a new simulator announced itself")
    assert outcome.code is FailureCode.SIM_RESTARTED


def test_a_clock_going_back_ends_the_goal(driving) -> None:
    _, base, _, handle = driving
    base.sim_time = 0.4
    assert handle.wait(5.0)
    outcome = handle.result(timeout=2.0)
    assert outcome.status is GoalStatus.ABORTED
    assert outcome.reason.startswith(f"{SIM_RESTARTED}: its clock went back")
    assert outcome.code is FailureCode.SIM_RESTARTED


def test_a_simulator_started_while_the_plan_is_made_ends_the_goal(tmp_path) -> None:
    """The plan was made from the old simulator's robot: following it would be wrong too."""
    service, _, sim = navigation(tmp_path)
    token = sim.transport.declare_token(sim.keys.alive("sim"))
    base = StandingBase(sim)
    wait_for(lambda: base.steps > 2)
    planned = service._planner.plan

    def plan_while_the_simulator_restarts(*args, **kwargs):
        token.close()
        sim.transport.declare_token(sim.keys.alive("sim"))
        return planned(*args, **kwargs)

    service._planner.plan = plan_while_the_simulator_restarts
    client = ActionClient(Node("control", "r", sim.transport), sim.keys.navigate, NavigateGoal,
                          NavigateFeedback, NavigateResult)
    try:
        handle = client.send_goal(GOAL, lambda _: None, timeout=5.0)
        assert handle.wait(5.0)
        outcome = handle.result(timeout=2.0)
        assert outcome.status is GoalStatus.ABORTED
        assert outcome.code is FailureCode.SIM_RESTARTED
    finally:
        base.close()
