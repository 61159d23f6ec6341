"""The robot's time and the planners': scripted services whose planning takes a known time
(navigation's path 1.5 s of the drive's 4 s, the detector's 0.75 s at the stop's look, the
harvest's 1.25 s of its 4 s), and each stop's report splitting its seconds between them."""

from __future__ import annotations

import pytest

from fabric.node import Node
from schemas.harvest import HarvestResult
from schemas.mission import MissionGoal
from schemas.navigation import NavigateResult
from schemas.perception import FruitList, FruitQuery
from schemas.sim import Clock
from tests.unit.services.control.test_mission import Fleet, Harvest, Navigation, Perception

PLAN_S, DRIVE_S, DETECT_S, HARVEST_PLAN_S, HARVEST_S = 1.5, 4.0, 0.75, 1.25, 4.0


class PlanningNavigation(Navigation):
    """Drives for DRIVE_S of sim time, PLAN_S of it spent planning the path."""

    def __init__(self, node: Node) -> None:
        super().__init__(node, step_s=DRIVE_S)
        self.sim_time = 0.0  # the executor's clock starts there too

    def _execute(self, goal) -> NavigateResult:
        return super()._execute(goal).model_copy(update={"compute_seconds": PLAN_S})


class SlowPerception(Perception):
    """Its detector takes DETECT_S of sim time: the clock runs on while it answers."""

    def __init__(self, node: Node, navigation: Navigation) -> None:
        super().__init__(node)
        self._navigation = navigation

    def _on_fruits(self, query: FruitQuery) -> FruitList:
        self._navigation.sim_time += DETECT_S
        self._node.publish(self._node.keys.clock, Clock, sim_time=self._navigation.sim_time,
                           real_time_factor=1.0)
        return super()._on_fruits(query)


class PlanningHarvest(Harvest):
    def _execute(self, goal) -> HarvestResult:
        result = super()._execute(goal)
        return result.model_copy(update={"sim_seconds": HARVEST_S,
                                         "compute_seconds": HARVEST_PLAN_S})


@pytest.fixture
def fleet(tmp_path):
    made = Fleet(tmp_path)
    yield made
    made.transport.close()


def test_a_tours_stop_counts_the_path_planning_and_the_look_as_the_planners(fleet) -> None:
    navigation: list[Navigation] = []

    def planning(node: Node) -> Navigation:
        navigation.append(PlanningNavigation(node))
        return navigation[0]

    fleet.start(navigation=planning, look_at_stops=True,
                perception=lambda node: SlowPerception(node, navigation[0]))
    (stop,) = fleet.run(MissionGoal(tree_ids=["tree1"])).stops
    assert stop.sim_seconds == pytest.approx(DRIVE_S + DETECT_S)  # the drive, then the look
    assert stop.compute_seconds == pytest.approx(PLAN_S + DETECT_S)
    robot = stop.sim_seconds - stop.compute_seconds
    assert robot == pytest.approx(DRIVE_S - PLAN_S)  # the base moving: 2.5 s


def test_a_harvests_stop_adds_the_harvests_planning(fleet) -> None:
    fleet.start(navigation=PlanningNavigation, harvest=PlanningHarvest)
    stops = fleet.run(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"])).stops
    assert [s.tree_id for s in stops] == ["tree1"]
    (stop,) = stops
    assert (stop.sim_seconds, stop.harvest_seconds) == pytest.approx((DRIVE_S, HARVEST_S))
    assert stop.compute_seconds == pytest.approx(PLAN_S + HARVEST_PLAN_S)
    robot = stop.sim_seconds + stop.harvest_seconds - stop.compute_seconds
    assert robot == pytest.approx(DRIVE_S - PLAN_S + HARVEST_S - HARVEST_PLAN_S)  # 5.25 s
