"""The mission executor's behaviour through its mission action (in-memory fabric, scripted
services): when a stop counts as reached, what navigation, the harvest service and perception
are asked, what each stop's report and the mission's result say, how a goal is refused, and how
navigation that does not answer in time, a mission canceled mid-stop and a service that does not
come back are reported."""

from __future__ import annotations

import math
import threading

import pytest

from fabric.action import Aborted, ActionClient, ActionServer, GoalRejected, ServerGoal
from fabric.memory import MemoryTransport
from fabric.node import Node, Rejected
from schemas.action import GoalStatus
from schemas.base import Time
from schemas.canopy import CanopyQuery, CanopyReport
from schemas.failure import FailureCode
from schemas.geometry import Pose2D, Twist2D, Vector3
from schemas.harvest import (
    FruitOutcome,
    HarvestFeedback,
    HarvestGoal,
    HarvestResult,
    SkipReason,
    Station,
    StationPlan,
    StationRequest,
    ViewStation,
    ViewStationPlan,
    ViewStationRequest,
)
from schemas.mission import MissionFeedback, MissionGoal, MissionResult
from schemas.navigation import NavigateFeedback, NavigateGoal, NavigateResult
from schemas.perception import FruitList, FruitQuery, PerceivedFruit
from schemas.sim import BaseState, Clock
from services.control import mission
from services.control.config import ControlConfig
from services.control.journal import read_journal
from services.control.node import ControlService
from services.sim.worldgen import generate_world

STILL = Twist2D(linear=0.0, angular=0.0)
WORLD = generate_world(2)
TREE1, TREE2 = WORLD.trees[0], WORLD.trees[1]


def _held(hold: bool | int | tuple[int, ...], number: int) -> bool:
    if isinstance(hold, tuple):
        return number in hold
    return hold is not False and number >= int(hold)


class Navigation:
    """Drives to each target, ending `offset` (dx, dyaw in degrees) from it, the clock `step_s`
    of sim time on; refuses or aborts the goals `script` names; `hold` keeps a goal running
    until it is canceled (True: every goal; a number: that goal and those after it; a tuple:
    those goals)."""

    def __init__(self, node: Node, offset=(0.0, 0.0), step_s: float = 0.0,
                 script: dict[int, tuple[str, FailureCode | None]] | None = None,
                 refuse: dict[int, tuple[str, FailureCode | None]] | None = None,
                 hold: bool | int | tuple[int, ...] = False) -> None:
        self._node, self._offset, self._step = node, offset, step_s
        self._script, self._refuse, self._hold = script or {}, refuse or {}, hold
        self.goals: list[NavigateGoal] = []
        self.refused = 0
        self.sim_time = 100.0
        self.holding = threading.Event()
        self.on_goal = lambda: None
        self._server = ActionServer(node, node.keys.navigate, NavigateGoal, NavigateFeedback,
                                    NavigateResult, self._execute, validate=self._validate)

    def _validate(self, _: NavigateGoal) -> None:
        self.refused += 1
        if self.refused in self._refuse:
            raise Rejected(*self._refuse[self.refused])

    def _execute(self, goal: ServerGoal[NavigateGoal, NavigateFeedback]) -> NavigateResult:
        self.goals.append(goal.goal)
        self.on_goal()
        target = goal.goal.target
        goal.publish_feedback(NavigateFeedback(pose=target, velocity=STILL,
                                               distance_remaining_m=1.5, phase="driving"))
        if _held(self._hold, len(self.goals)):
            self.holding.set()
            goal.cancel_requested.wait(10.0)
            raise Aborted("canceled", None)
        if len(self.goals) in self._script:
            raise Aborted(*self._script[len(self.goals)])
        self.sim_time += self._step
        self._node.publish(self._node.keys.clock, Clock, sim_time=self.sim_time,
                           real_time_factor=1.0)
        end = Pose2D(x=target.x + self._offset[0], y=target.y,
                     yaw=target.yaw + math.radians(self._offset[1]))
        self._node.publish(self._node.keys.base_state, BaseState, sim_time=self.sim_time,
                           pose=end, velocity=STILL)
        return NavigateResult(reached=True, final_pose=end, position_error_m=0.0,
                              yaw_error_deg=0.0, path_length_m=1.0, sim_seconds=self._step)


PICKED = FruitOutcome(fruit_id="f1", outcome="harvested", position_map=Vector3(x=1, y=0, z=1))
RULED_OUT = FruitOutcome(fruit_id="f2", outcome="skipped", reason="below",
                         skip=SkipReason.BELOW_THRESHOLD, position_map=Vector3(x=1, y=0, z=2))


class Harvest:
    """Harvests PICKED and RULED_OUT (or `outcomes`) in `seconds`; aborts or refuses the goals
    `script` or `refuse` names; plans the stations `stations` for the fruits ruled out, and the
    view stations `views` for every tree, each answer `delay_s` late; a harvest takes
    `harvest_s` of wall time, or with `hold` (as Navigation's) runs until it is canceled."""

    def __init__(self, node: Node, outcomes=(PICKED, RULED_OUT), seconds: float = 4.0,
                 script=None, refuse=None, stations=(), hold: bool | int | tuple[int, ...] = False,
                 views=(), delay_s: float = 0.0, harvest_s: float = 0.0) -> None:
        self._node, self._outcomes, self._seconds = node, list(outcomes), seconds
        self._script, self._refuse = script or {}, refuse or {}
        self._stations, self._hold, self._views = list(stations), hold, list(views)
        self._delay, self._harvest_s = delay_s, harvest_s
        self.goals: list[HarvestGoal] = []
        self.requests: list[StationRequest] = []
        self.refused = 0
        self.holding = threading.Event()
        self.on_goal = lambda: None
        self._server = ActionServer(node, node.keys.harvest, HarvestGoal, HarvestFeedback,
                                    HarvestResult, self._execute, validate=self._validate)
        node.serve(node.keys.stations, StationRequest, self._on_stations)
        node.serve(node.keys.view_stations, ViewStationRequest, self._on_view_stations)

    def _validate(self, _: HarvestGoal) -> None:
        self.refused += 1
        if self.refused in self._refuse:
            raise Rejected(*self._refuse[self.refused])

    def _execute(self, goal: ServerGoal) -> HarvestResult:
        self.goals.append(goal.goal)
        self.on_goal()
        if _held(self._hold, len(self.goals)):
            self.holding.set()
            goal.cancel_requested.wait(10.0)
            raise Aborted("harvest canceled", None)
        threading.Event().wait(self._harvest_s)  # the arm at work
        if len(self.goals) in self._script:
            raise Aborted(*self._script[len(self.goals)])
        return HarvestResult(outcomes=self._outcomes, sim_seconds=self._seconds)

    def _on_stations(self, request: StationRequest) -> StationPlan:
        self.requests.append(request)
        threading.Event().wait(self._delay)  # a slow planner
        return StationPlan(header=self._node.header(self._node.keys.stations),
                           stations=self._stations, unreachable=[])


    def _on_view_stations(self, request: ViewStationRequest) -> ViewStationPlan:
        threading.Event().wait(self._delay)
        return ViewStationPlan(header=self._node.header(self._node.keys.view_stations),
                               stations=self._views, unseen_voxels=100)


class Perception:
    """Sees `fruits` fruits at every look; keeps each query, and each canopy query."""

    def __init__(self, node: Node, fruits: int = 3) -> None:
        self._node, self._fruits = node, fruits
        self.queries: list[FruitQuery] = []
        self.canopy: list[CanopyQuery] = []
        node.serve(node.keys.fruits, FruitQuery, self._on_fruits)
        node.serve(node.keys.canopy, CanopyQuery, self._on_canopy)

    def _on_fruits(self, query: FruitQuery) -> FruitList:
        self.queries.append(query)
        stamp = Time(sec=0, nsec=0)
        fruits = [PerceivedFruit(id=f"p{i}", position_base=Vector3(x=1, y=0, z=1),
                                 position_map=Vector3(x=1, y=0, z=1), radius_m=0.04,
                                 confidence=0.9, views=1, image_stamp=stamp)
                  for i in range(self._fruits)]
        return FruitList(header=self._node.header(self._node.keys.fruits), image_stamp=stamp,
                         sim_time=0.0, detections=self._fruits, fruits=fruits, detect_ms=0.0,
                         total_ms=0.0)

    def _on_canopy(self, query: CanopyQuery) -> CanopyReport:
        self.canopy.append(query)
        return CanopyReport(header=self._node.header(self._node.keys.canopy), trees=[])


class Fleet:
    def __init__(self, tmp_path) -> None:
        self.tmp_path = tmp_path
        self.transport = MemoryTransport()
        self.nodes = {name: Node(name, "r", self.transport)
                      for name in ("sim", "navigation", "perception", "harvest", "cli")}
        self.tokens: dict[str, object] = {}
        self.feedback: list[MissionFeedback] = []

    def start(self, navigation=None, harvest=None, perception=None,
              alive=("sim", "navigation", "perception", "harvest"), pose=True, **config):
        world = self.tmp_path / "w.json"
        world.write_text(WORLD.model_dump_json())
        config = {"look_at_stops": False, "service_return_timeout_s": 0.5, **config}
        self.control_node = Node("control", "r", self.transport)
        self.control = ControlService(self.control_node, ControlConfig(world=str(world),
                                                                       **config))
        self.navigation = (navigation or Navigation)(self.nodes["navigation"])
        self.harvest = (harvest or Harvest)(self.nodes["harvest"])
        self.perception = (perception or Perception)(self.nodes["perception"])
        for name in alive:
            self.tokens[name] = self.transport.declare_token(self.nodes["sim"].keys.alive(name))
        if pose:
            sim = self.nodes["sim"]
            sim.publish(sim.keys.base_state, BaseState, sim_time=0.0, pose=WORLD.robot_start,
                        velocity=STILL)
        self.client = ActionClient(self.nodes["cli"], self.nodes["cli"].keys.mission,
                                   MissionGoal, MissionFeedback, MissionResult)
        return self

    def send(self, goal: MissionGoal):
        return self.client.send_goal(goal, self.feedback.append, timeout=5.0)

    def run(self, goal: MissionGoal, status=GoalStatus.SUCCEEDED) -> MissionResult:
        handle = self.send(goal)
        assert handle.wait(30.0)
        outcome = handle.result(timeout=5.0)
        assert outcome.status is status, outcome.reason
        return outcome.result


@pytest.fixture
def fleet(tmp_path):
    made = Fleet(tmp_path)
    yield made
    made.transport.close()


def _at(x: float, yaw_deg: float):
    return lambda node: Navigation(node, offset=(x, yaw_deg))


TOUR = MissionGoal(tree_ids=["tree1"])


@pytest.mark.parametrize(("dx", "dyaw", "reached"), [
    (0.08, 0.0, True),  # beyond the stop's 0.05 m tolerance, within the 0.10 m it accepts
    (0.12, 0.0, False),
    (0.0, 4.0, True),  # beyond the 2 degrees navigation aims for, within the 5 accepted
    (0.0, 6.0, False),
    (0.09, 4.5, True)])
def test_a_stop_is_reached_within_the_accepted_errors_and_not_beyond(fleet, dx, dyaw,
                                                                     reached) -> None:
    stop = fleet.start(navigation=_at(dx, dyaw)).run(TOUR).stops[0]
    assert stop.reached is reached
    assert stop.position_error_m == pytest.approx(dx, abs=1e-4)
    assert stop.yaw_error_deg == pytest.approx(dyaw, abs=1e-3)
    assert (stop.tree_id, stop.target, stop.side, stop.station) == (
        "tree1", TREE1.nominal_stop, "lane", False)


@pytest.mark.parametrize(("dx", "dyaw", "reached"), [(0.15, 0.0, True), (0.25, 0.0, False),
                                                     (0.0, 8.0, True), (0.0, 12.0, False)])
def test_the_accepted_errors_are_the_configured_ones(fleet, dx, dyaw, reached) -> None:
    fleet.start(navigation=_at(dx, dyaw), accept_position_error_m=0.2, accept_yaw_error_deg=10.0)
    assert fleet.run(TOUR).stops[0].reached is reached


def test_errors_are_reported_rounded(fleet) -> None:
    stop = fleet.start(navigation=_at(0.0123456, 1.23456)).run(TOUR).stops[0]
    assert stop.position_error_m == 0.0123
    assert stop.yaw_error_deg == 1.235


def test_navigation_is_asked_for_each_stop_with_the_stop_tolerances(fleet) -> None:
    fleet.start(stop_position_tolerance_m=0.07, stop_yaw_tolerance_deg=3.0)
    fleet.run(MissionGoal(tree_ids=["tree2", "tree1"]))
    goals = fleet.navigation.goals
    assert [g.target for g in goals] == [TREE2.nominal_stop, TREE1.nominal_stop]
    assert [g.position_tolerance_m for g in goals] == [0.07, 0.07]
    assert [g.yaw_tolerance_rad for g in goals] == pytest.approx([math.radians(3.0)] * 2)


def test_the_default_stop_tolerances_are_5_cm_and_2_degrees(fleet) -> None:
    fleet.start().run(TOUR)
    goal = fleet.navigation.goals[0]
    assert goal.position_tolerance_m == 0.05
    assert goal.yaw_tolerance_rad == pytest.approx(0.0349066, abs=1e-7)


def test_the_mission_and_each_stop_take_the_simulators_time(fleet) -> None:
    fleet.start(navigation=lambda node: Navigation(node, step_s=7.5),
                journal_path=str(fleet.tmp_path / "journal.json"))
    fleet.nodes["sim"].publish(fleet.nodes["sim"].keys.clock, Clock, sim_time=100.0,
                               real_time_factor=1.0)
    result = fleet.run(MissionGoal(tree_ids=["tree1", "tree2"]))
    assert [s.sim_seconds for s in result.stops] == [7.5, 7.5]
    assert result.sim_seconds == 15.0
    assert 0.0 <= result.wall_seconds < 30.0
    journal = read_journal(fleet.tmp_path / "journal.json")
    assert journal is not None and journal.sim_seconds == 15.0
    assert journal.wall_seconds == result.wall_seconds and journal.finished


def test_a_tour_looks_at_each_reached_stop_and_reports_what_it_saw(fleet) -> None:
    fleet.start(navigation=lambda node: Navigation(node, script={
        2: ("no path to the goal", FailureCode.NOT_REACHABLE)}), look_at_stops=True)
    result = fleet.run(MissionGoal(tree_ids=["tree1", "tree2"]))
    assert [s.reached for s in result.stops] == [True, False]
    assert [s.fruits_perceived for s in result.stops] == [3, None]
    assert [q.forget for q in fleet.perception.queries] == [True]
    assert result.kind == "tour" and result.system is None


def test_a_tour_whose_fruit_service_does_not_answer_reports_no_count(fleet) -> None:
    fleet.start(perception=lambda node: None, look_at_stops=True)
    assert fleet.run(TOUR).stops[0].fruits_perceived is None


def test_a_tour_does_not_look_where_looking_is_turned_off(fleet) -> None:
    fleet.start(look_at_stops=False)
    assert fleet.run(TOUR).stops[0].fruits_perceived is None
    assert fleet.perception.queries == []


def test_navigations_feedback_is_relayed_with_the_stop_it_is_for(fleet) -> None:
    fleet.start().run(MissionGoal(tree_ids=["tree2", "tree1"]))
    assert [(f.stop_index, f.stop_count, f.tree_id, f.phase, f.distance_remaining_m)
            for f in fleet.feedback] == [(0, 2, "tree2", "driving", 1.5),
                                         (1, 2, "tree1", "driving", 1.5)]
    assert [f.pose for f in fleet.feedback] == [TREE2.nominal_stop, TREE1.nominal_stop]


def test_a_harvest_is_asked_with_the_system_and_perceives_afresh_at_each_tree(fleet) -> None:
    fleet.start()
    result = fleet.run(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1", "tree2"]))
    goals = fleet.harvest.goals
    assert [(g.system, g.tree_id, g.new_tree, g.retry, g.fruit_ids, g.views) for g in goals] == [
        ("rm", "tree1", True, False, None, None), ("rm", "tree2", True, False, None, None)]
    assert [g.base_after_sim_s for g in goals] == [None, None]  # navigation gave no sim time
    stop = result.stops[0]
    assert stop.outcomes == [PICKED, RULED_OUT] and stop.harvest_seconds == 4.0
    assert stop.fruits_perceived == 2 and not stop.harvest_failed
    assert result.kind == "harvest" and result.system == "rm"
    assert fleet.perception.queries == []  # a harvest does not look first


def test_irm_plans_stations_for_the_fruits_ruled_out_and_harvests_only_those_there(
        fleet) -> None:
    station = Pose2D(x=TREE1.nominal_stop.x + 0.4, y=TREE1.nominal_stop.y,
                     yaw=TREE1.nominal_stop.yaw)
    fleet.start(harvest=lambda node: Harvest(node, stations=[
        Station(pose=station, fruit_ids=["f2"])]))
    result = fleet.run(MissionGoal(kind="harvest", system="irm", tree_ids=["tree1"],
                                   sides="both"))
    assert [(s.tree_id, s.side, s.station, s.target) for s in result.stops] == [
        ("tree1", "lane", False, TREE1.nominal_stop), ("tree1", "lane", True, station),
        ("tree1", "far", False, TREE1.far_stop), ("tree1", "far", True, station)]
    request = fleet.harvest.requests[0]
    assert [(f.id, f.position_map) for f in request.fruits] == [("f2", RULED_OUT.position_map)]
    # touring both sides, each side's stations stay in its lane, facing as its stop does
    assert [r.facing_yaw for r in fleet.harvest.requests] == pytest.approx(
        [TREE1.nominal_stop.yaw, TREE1.far_stop.yaw])
    goals = fleet.harvest.goals
    assert [(g.fruit_ids, g.new_tree) for g in goals] == [
        (None, True), (["f2"], False), (None, True), (["f2"], False)]


def test_one_lane_irm_plans_nominal_stations_on_either_side(fleet) -> None:
    fleet.start()
    fleet.run(MissionGoal(kind="harvest", system="irm", tree_ids=["tree1"], sides="lane"))
    assert fleet.harvest.requests[0].facing_yaw is None
    assert [q.reset for q in fleet.perception.canopy] == [True, False]


def test_a_station_not_reached_is_reported_and_not_harvested(fleet) -> None:
    station = Pose2D(x=TREE1.nominal_stop.x + 0.4, y=TREE1.nominal_stop.y, yaw=0.0)
    fleet.start(navigation=lambda node: Navigation(node, script={
        2: ("no path to the goal", FailureCode.NOT_REACHABLE)}),
        harvest=lambda node: Harvest(node, stations=[Station(pose=station, fruit_ids=["f2"])]))
    result = fleet.run(MissionGoal(kind="harvest", system="irm", tree_ids=["tree1"],
                                   sides="both"))
    assert [(s.station, s.reached) for s in result.stops[:2]] == [(False, True), (True, False)]
    assert result.stops[1].code is FailureCode.NOT_REACHABLE
    assert len(fleet.harvest.goals) == 3  # the nominal stop's, the far stop's and its station's


def test_a_stop_not_reached_is_not_harvested(fleet) -> None:
    fleet.start(navigation=_at(0.3, 0.0))
    result = fleet.run(MissionGoal(kind="harvest", system="irm", tree_ids=["tree1"]))
    assert [s.reached for s in result.stops] == [False]
    assert fleet.harvest.goals == [] and fleet.harvest.requests == []


def test_a_refused_harvest_is_reported_as_failed_with_the_refusal(fleet) -> None:
    fleet.start(harvest=lambda node: Harvest(node, refuse={1: ("arm not ready",
                                                               FailureCode.INVALID_GOAL)}))
    stop = fleet.run(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"])).stops[0]
    assert stop.reached and stop.harvest_failed and stop.code is FailureCode.INVALID_GOAL
    assert stop.reason == "harvest refused: arm not ready" and stop.outcomes == []


def test_a_harvest_aborted_is_reported_with_its_status_and_reason(fleet) -> None:
    fleet.start(harvest=lambda node: Harvest(node, script={1: ("the gripper jammed",
                                                               FailureCode.INTERNAL)}))
    stop = fleet.run(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"])).stops[0]
    assert stop.harvest_failed and stop.code is FailureCode.INTERNAL
    assert stop.reason == "harvest aborted: the gripper jammed"
    assert len(fleet.harvest.goals) == 1


@pytest.mark.parametrize("code", [FailureCode.BUSY, FailureCode.NO_BASE_STATE,
                                  FailureCode.TIMEOUT])
def test_a_harvest_refused_or_aborted_by_a_restart_is_sent_again(fleet, code) -> None:
    fleet.start(harvest=lambda node: Harvest(node, script={1: ("restarted", code)}))
    stop = fleet.run(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"])).stops[0]
    assert not stop.harvest_failed and stop.outcomes == [PICKED, RULED_OUT]
    assert [g.retry for g in fleet.harvest.goals] == [False, True]


def test_a_harvest_refused_busy_is_sent_again_once_it_is_free(fleet) -> None:
    fleet.start(harvest=lambda node: Harvest(node, refuse={1: ("busy with goal g0",
                                                               FailureCode.BUSY)}))
    stop = fleet.run(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"])).stops[0]
    assert not stop.harvest_failed and len(fleet.harvest.goals) == 1


def test_harvest_retries_follow_the_configured_count(fleet) -> None:
    fleet.start(harvest=lambda node: Harvest(node, script={
        i: ("lost", FailureCode.SERVER_LOST) for i in range(1, 10)}), harvest_retries=1)
    stop = fleet.run(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"])).stops[0]
    assert len(fleet.harvest.goals) == 2 and stop.harvest_failed


def test_a_harvest_whose_service_does_not_come_back_says_so(fleet) -> None:
    def gone(node):
        harvest = Harvest(node, script={1: ("lost the action server", FailureCode.SERVER_LOST)})
        # the harvest service stops for good
        harvest.on_goal = lambda: fleet.tokens.pop("harvest").close()
        return harvest

    fleet.start(harvest=gone)
    stop = fleet.run(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"])).stops[0]
    assert stop.harvest_failed and stop.code is FailureCode.SERVER_LOST
    # the action client hears the server's token go, and says so
    assert stop.reason == ("harvest aborted: lost the action server: harvest stopped; harvest "
                           "did not come back within 0.5 s")
    assert len(fleet.harvest.goals) == 1


def test_a_navigation_goal_that_does_not_end_in_time_is_canceled_and_reported(fleet) -> None:
    fleet.start(navigation=lambda node: Navigation(node, hold=True), navigate_timeout_s=0.3)
    stop = fleet.run(TOUR).stops[0]
    assert not stop.reached and stop.reason == "navigation timed out"
    assert stop.code is FailureCode.TIMEOUT
    assert len(fleet.navigation.goals) == 1  # a timeout is not a restart


def test_a_navigation_that_does_not_come_back_ends_the_stop_saying_so(fleet) -> None:
    def gone(node):
        navigation = Navigation(node, script={1: ("lost the action server",
                                                  FailureCode.SERVER_LOST)})
        navigation.on_goal = lambda: fleet.tokens.pop("navigation").close()
        return navigation

    fleet.start(navigation=gone)
    stop = fleet.run(TOUR).stops[0]
    assert not stop.reached and stop.code is FailureCode.SERVER_LOST
    assert stop.reason == ("lost the action server: navigation stopped; navigation did not come "
                           "back within 0.5 s")


def test_a_navigation_goal_refused_busy_is_sent_again(fleet) -> None:
    fleet.start(navigation=lambda node: Navigation(node, refuse={
        1: ("busy with goal g0", FailureCode.BUSY)}))
    stop = fleet.run(TOUR).stops[0]
    assert stop.reached and len(fleet.navigation.goals) == 1


def test_navigation_retries_follow_the_configured_count(fleet) -> None:
    fleet.start(navigation=lambda node: Navigation(node, script={
        i: ("restarted", FailureCode.SIM_RESTARTED) for i in range(1, 10)}), navigate_retries=1)
    stop = fleet.run(TOUR).stops[0]
    assert not stop.reached and len(fleet.navigation.goals) == 2


def test_a_mission_canceled_mid_drive_stops_there_and_is_not_finished(fleet) -> None:
    fleet.start(navigation=lambda node: Navigation(node, hold=True),
                journal_path=str(fleet.tmp_path / "journal.json"))
    handle = fleet.send(MissionGoal(tree_ids=["tree1", "tree2"]))
    assert fleet.navigation.holding.wait(10.0)
    handle.cancel()
    assert handle.wait(30.0)
    outcome = handle.result(timeout=5.0)
    assert outcome.status is GoalStatus.CANCELED
    assert [(s.tree_id, s.reached, s.reason) for s in outcome.result.stops] == [
        ("tree1", False, "mission canceled")]
    assert len(fleet.navigation.goals) == 1
    journal = read_journal(fleet.tmp_path / "journal.json")
    # the part it was cut short in is not done: a resumed mission does it again
    assert journal is not None and not journal.finished and journal.done == []


def test_a_mission_canceled_mid_harvest_is_not_a_failed_harvest(fleet) -> None:
    fleet.start(harvest=lambda node: Harvest(node, hold=True))
    handle = fleet.send(MissionGoal(kind="harvest", system="irm", tree_ids=["tree1", "tree2"]))
    assert fleet.harvest.holding.wait(10.0)
    handle.cancel()
    assert handle.wait(30.0)
    outcome = handle.result(timeout=5.0)
    assert outcome.status is GoalStatus.CANCELED
    stops = outcome.result.stops
    assert [(s.tree_id, s.reached, s.harvest_failed) for s in stops] == [("tree1", True, False)]
    assert stops[0].reason == "harvest canceled: harvest canceled"
    assert fleet.harvest.requests == []  # no stations planned once canceled


def test_a_harvest_goal_is_refused_naming_each_harvester_that_is_down(fleet) -> None:
    fleet.start(alive=("sim", "navigation"))
    with pytest.raises(GoalRejected) as caught:
        fleet.send(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"]))
    assert str(caught.value) == ("perception and harvest not running (no liveliness token): "
                                 "`orchard status` shows why")
    assert fleet.run(TOUR).stops[0].reached  # a tour needs neither


def test_a_goal_is_refused_before_the_simulator_sent_a_pose(fleet) -> None:
    fleet.start(pose=False)
    with pytest.raises(GoalRejected) as caught:
        fleet.send(TOUR)
    assert str(caught.value) == "no base state from the simulator yet"


def test_a_resume_with_an_unreadable_journal_is_refused_saying_so(fleet) -> None:
    path = fleet.tmp_path / "journal.json"
    path.write_text("{}")
    fleet.start(journal_path=str(path))
    with pytest.raises(GoalRejected) as caught:
        fleet.send(MissionGoal(resume=True))
    assert str(caught.value) == f"{path}: not a mission journal (1 errors)"


def test_a_resume_without_a_journal_path_is_refused(fleet) -> None:
    fleet.start()
    with pytest.raises(GoalRejected, match="no mission to resume"):
        fleet.send(MissionGoal(resume=True))


def test_the_service_announces_itself_once_it_has_a_pose(fleet) -> None:
    fleet.start()
    seen = threading.Event()
    fleet.transport.watch_liveliness(fleet.nodes["cli"].keys.alive("control"),
                                     lambda _key, alive: alive and seen.set())
    runner = threading.Thread(target=fleet.control.run, daemon=True)
    runner.start()
    assert seen.wait(10.0)
    fleet.control_node.close()  # its shutdown: run returns
    runner.join(10.0)
    assert not runner.is_alive()


def _pose(x: float, y: float, yaw: float) -> Pose2D:
    return Pose2D(x=x, y=y, yaw=yaw)


LANE_VIEW = _pose(TREE1.nominal_stop.x + 0.3, TREE1.nominal_stop.y, TREE1.nominal_stop.yaw + 0.5)
FAR_VIEW = _pose(TREE1.far_stop.x - 0.3, TREE1.far_stop.y, TREE1.far_stop.yaw - 0.5)
STATION = _pose(TREE1.nominal_stop.x - 0.4, TREE1.nominal_stop.y, TREE1.nominal_stop.yaw)


def _views_and_stations(node: Node, **kwargs) -> Harvest:
    """View stations facing either lane (the far one listed first), and one station for the
    fruits ruled out at every harvest."""
    return Harvest(node, views=[ViewStation(pose=FAR_VIEW, views=[2], gain_voxels=50.0),
                                ViewStation(pose=LANE_VIEW, views=[0, 3], gain_voxels=80.0)],
                   stations=[Station(pose=STATION, fruit_ids=["f2"])], **kwargs)


def test_one_lane_irm_looks_from_each_view_station_in_the_lane_it_faces(fleet) -> None:
    """The lane's view station (within 90 degrees of the stop's heading) at once, the other on
    the way back; each harvest's ruled-out fruit from a station; every visit's feedback says it
    is the tree's, and a harvest never asks the fruit service itself."""
    fleet.start(harvest=_views_and_stations, look_at_stops=True)
    result = fleet.run(MissionGoal(kind="harvest", system="irm", tree_ids=["tree1"]))
    assert [(s.side, s.station, s.target) for s in result.stops] == [
        ("lane", False, TREE1.nominal_stop), ("lane", True, STATION),
        ("lane", True, LANE_VIEW), ("lane", True, STATION),
        ("far", True, FAR_VIEW), ("far", True, STATION)]
    goals = fleet.harvest.goals
    assert [(g.new_tree, g.views, g.fruit_ids) for g in goals] == [
        (True, None, None), (False, None, ["f2"]), (False, [0, 3], None), (False, None, ["f2"]),
        (True, [2], None), (False, None, ["f2"])]
    # from a view station, its stations are kept to its lane, facing as it does
    facing = [r.facing_yaw for r in fleet.harvest.requests]
    assert facing[0] is None and facing[1:] == pytest.approx([LANE_VIEW.yaw, FAR_VIEW.yaw])
    assert [(f.stop_index, f.stop_count, f.tree_id) for f in fleet.feedback] == [
        (0, 1, "tree1")] * 6
    assert [f.pose for f in fleet.feedback] == [s.target for s in result.stops]
    assert fleet.perception.queries == []
    assert all(s.fruits_perceived == 2 for s in result.stops)  # the harvest's own count


def test_irm_with_no_fruit_ruled_out_plans_no_station(fleet) -> None:
    fleet.start(harvest=lambda node: Harvest(node, outcomes=[PICKED]))
    result = fleet.run(MissionGoal(kind="harvest", system="irm", tree_ids=["tree1"],
                                   sides="both"))
    assert fleet.harvest.requests == [] and [s.station for s in result.stops] == [False, False]


def test_a_mission_canceled_at_a_station_visits_no_other(fleet) -> None:
    two = [Station(pose=STATION, fruit_ids=["f2"]), Station(pose=LANE_VIEW, fruit_ids=["f3"])]
    fleet.start(navigation=lambda node: Navigation(node, hold=2),
                harvest=lambda node: Harvest(node, stations=two))
    handle = fleet.send(MissionGoal(kind="harvest", system="irm", tree_ids=["tree1", "tree2"],
                                    sides="both"))
    assert fleet.navigation.holding.wait(10.0)
    handle.cancel()
    assert handle.wait(30.0)
    outcome = handle.result(timeout=5.0)
    assert outcome.status is GoalStatus.CANCELED
    assert [(s.target, s.station, s.reached, s.reason) for s in outcome.result.stops] == [
        (TREE1.nominal_stop, False, True, ""), (STATION, True, False, "mission canceled")]
    assert len(fleet.navigation.goals) == 2 and len(fleet.harvest.goals) == 1


def test_plans_slower_than_the_harvest_timeout_are_given_up(fleet) -> None:
    fleet.start(harvest=lambda node: _views_and_stations(node, delay_s=1.0),
                harvest_timeout_s=0.3)
    result = fleet.run(MissionGoal(kind="harvest", system="irm", tree_ids=["tree1"]))
    assert [(s.target, s.station) for s in result.stops] == [(TREE1.nominal_stop, False)]
    assert len(fleet.harvest.requests) == 1  # asked, and given up


def test_a_station_harvest_sent_again_after_a_restart_perceives_afresh(fleet) -> None:
    fleet.start(harvest=lambda node: Harvest(node, stations=[
        Station(pose=STATION, fruit_ids=["f2"])], script={2: ("lost", FailureCode.SERVER_LOST)}))
    fleet.run(MissionGoal(kind="harvest", system="irm", tree_ids=["tree1"], sides="both"))
    goals = fleet.harvest.goals
    assert [(g.fruit_ids, g.retry) for g in goals[:3]] == [
        (None, False), (["f2"], False), (["f2"], True)]


def test_a_harvest_refused_busy_with_a_crashed_executors_goal_cancels_it_first(fleet) -> None:
    fleet.start(harvest=lambda node: Harvest(node, hold=(1,)))
    keys = fleet.nodes["cli"].keys
    crashed = ActionClient(Node("crashed", "r", fleet.transport), keys.harvest, HarvestGoal,
                           HarvestFeedback, HarvestResult)
    crashed.send_goal(HarvestGoal(system="rm", tree_id="tree1", new_tree=True))
    assert fleet.harvest.holding.wait(10.0)
    stop = fleet.run(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"])).stops[0]
    assert not stop.harvest_failed and stop.outcomes == [PICKED, RULED_OUT]
    assert len(fleet.harvest.goals) == 2  # the orphan, canceled; then the mission's


def test_a_drive_refused_busy_with_a_crashed_executors_goal_cancels_it_first(fleet) -> None:
    fleet.start(navigation=lambda node: Navigation(node, hold=(1,)))
    keys = fleet.nodes["cli"].keys
    crashed = ActionClient(Node("crashed", "r", fleet.transport), keys.navigate, NavigateGoal,
                           NavigateFeedback, NavigateResult)
    crashed.send_goal(NavigateGoal(target=TREE2.nominal_stop))
    assert fleet.navigation.holding.wait(10.0)
    stop = fleet.run(TOUR).stops[0]
    assert stop.reached and len(fleet.navigation.goals) == 2


def test_a_harvest_longer_than_a_poll_and_within_its_timeout_completes(fleet) -> None:
    fleet.start(harvest=lambda node: Harvest(node, harvest_s=0.6), harvest_timeout_s=20.0)
    stop = fleet.run(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"])).stops[0]
    assert not stop.harvest_failed and stop.outcomes == [PICKED, RULED_OUT]


def test_a_harvest_that_outlasts_its_timeout_is_canceled_and_failed(fleet) -> None:
    fleet.start(harvest=lambda node: Harvest(node, hold=True), harvest_timeout_s=0.5)
    stop = fleet.run(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"])).stops[0]
    assert stop.harvest_failed and stop.code is None
    assert stop.reason == "harvest canceled: harvest canceled"
    assert len(fleet.harvest.goals) == 1


def test_a_drive_longer_than_a_poll_and_within_its_timeout_is_reached(fleet) -> None:
    class Slow(Navigation):
        def _execute(self, goal):
            threading.Event().wait(0.6)
            return super()._execute(goal)

    fleet.start(navigation=Slow, navigate_timeout_s=20.0)
    assert fleet.run(TOUR).stops[0].reached


def test_a_harvest_that_ignores_its_cancel_is_reported_as_not_ended(fleet, monkeypatch) -> None:
    """Past its timeout the harvest is canceled; one still running a while after that, and
    without a result a while later, is given up (5 s each in the service, 0.5 s here)."""
    monkeypatch.setattr(mission, "CANCEL_WAIT_S", 0.5)
    monkeypatch.setattr(mission, "RESULT_WAIT_S", 0.5)
    release = threading.Event()

    class Deaf(Harvest):
        def _execute(self, goal):
            self.goals.append(goal.goal)
            release.wait(30.0)  # deaf to the cancel
            raise Aborted("released", None)

    fleet.start(harvest=Deaf, harvest_timeout_s=0.3, harvest_retries=0)
    try:
        stop = fleet.run(MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"])).stops[0]
    finally:
        release.set()
    assert stop.harvest_failed and stop.code is FailureCode.TIMEOUT
    assert stop.reason == "the harvest did not end"
    assert len(fleet.harvest.goals) == 1
