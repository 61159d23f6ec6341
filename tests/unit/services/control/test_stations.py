"""irm: the mission executor asks for stations for the fruits ruled out from the nominal stop
(skip reasons below_threshold and no_grasp), and for no others; in the paper's one-lane protocol
it also looks from the view stations the harvest service plans, this lane's at once and the
other lane's on one pass back (in-memory fabric, scripted services).
"""

from __future__ import annotations

import pytest

from fabric.action import ActionClient, ActionServer
from fabric.memory import MemoryTransport
from fabric.node import Node
from schemas.action import GoalStatus
from schemas.geometry import Pose2D, Twist2D, Vector3
from schemas.harvest import (
    FruitOutcome,
    HarvestFeedback,
    HarvestGoal,
    HarvestResult,
    SkipReason,
    StationPlan,
    StationRequest,
    ViewStation,
    ViewStationPlan,
    ViewStationRequest,
)
from schemas.mission import MissionFeedback, MissionGoal, MissionResult
from schemas.sim import BaseState
from services.control.config import ControlConfig
from services.control.node import ControlService
from services.sim.worldgen import generate_world
from tests.unit.services.control.test_mission_faults import ScriptedNavigation


def _skipped(fruit_id: str, reason: str, skip: SkipReason | None) -> FruitOutcome:
    return FruitOutcome(fruit_id=fruit_id, outcome="skipped", reason=reason, skip=skip,
                        position_map=Vector3(x=3.5, y=0.0, z=1.5))


OUTCOMES = [
    _skipped("ruled_out", "CRS 0.100 below the 40th percentile (0.300)",
             SkipReason.BELOW_THRESHOLD),
    _skipped("too_far", "outside the workspace (1.40 m from the shoulder, boundary 1.10 m)",
             SkipReason.OUTSIDE_WORKSPACE),
    _skipped("text_only", "CRS 0.200 below the 40th percentile (0.300)", None),
    _skipped("no_grasp", "no collision-free grasp from here among the surveyed trees",
             SkipReason.NO_GRASP),
    FruitOutcome(fruit_id="picked", outcome="harvested", position_map=Vector3(x=3.5, y=0.0,
                                                                             z=1.2)),
]


def _view(x: float, y: float, yaw: float) -> ViewStation:
    return ViewStation(pose=Pose2D(x=x, y=y, yaw=yaw), views=[4, 1], gain_voxels=100.0)


class ScriptedHarvest:
    """Answers every harvest goal with OUTCOMES, every station request with no station, and
    every view-station request with one station in each lane beside the tree's stop."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self.asked: list[list[str]] = []
        self.goals: list[HarvestGoal] = []
        self.viewed: list[str] = []
        self._server = ActionServer(node, node.keys.harvest, HarvestGoal, HarvestFeedback,
                                    HarvestResult, self._harvest)
        node.serve(node.keys.stations, StationRequest, self._on_stations)
        node.serve(node.keys.view_stations, ViewStationRequest, self._on_view_stations)

    def _harvest(self, goal) -> HarvestResult:
        self.goals.append(goal.goal)
        return HarvestResult(outcomes=OUTCOMES, sim_seconds=1.0)

    def _on_view_stations(self, request: ViewStationRequest) -> ViewStationPlan:
        self.viewed.append(request.tree_id)
        stop = next(t for t in generate_world(2).trees if t.id == request.tree_id)
        here, there = stop.nominal_stop, stop.far_stop
        return ViewStationPlan(header=self._node.header(self._node.keys.view_stations),
                               stations=[_view(there.x, there.y, there.yaw),
                                         _view(here.x + 0.3, here.y, here.yaw)],
                               unseen_voxels=500)

    def _on_stations(self, request: StationRequest) -> StationPlan:
        self.asked.append([f.id for f in request.fruits])
        return StationPlan(header=self._node.header(self._node.keys.stations), stations=[],
                           unreachable=[f.id for f in request.fruits])


def start_fleet(tmp_path, make_harvest=ScriptedHarvest, **config):
    """Control (with ControlConfig overrides `config`) beside a scripted navigation and
    `make_harvest(node)`; the mission client, the harvest and the transport (to close)."""
    world = tmp_path / "w.json"
    world.write_text(generate_world(2).model_dump_json())
    transport = MemoryTransport()
    nodes = {name: Node(name, "r", transport)
             for name in ("sim", "navigation", "perception", "harvest")}
    ControlService(Node("control", "r", transport),
                   ControlConfig(world=str(world), look_at_stops=False, **config))
    ScriptedNavigation(nodes["navigation"], failures=0, reason="", code=None)
    scripted = make_harvest(nodes["harvest"])
    for node in nodes.values():
        node.announce()
    sim = nodes["sim"]
    sim.publish(sim.keys.base_state, BaseState, sim_time=0.0,
                pose=generate_world(2).robot_start, velocity=Twist2D(linear=0.0, angular=0.0))
    client = ActionClient(Node("cli", "r", transport), sim.keys.mission, MissionGoal,
                          MissionFeedback, MissionResult)
    return client, scripted, transport


@pytest.fixture
def harvest(tmp_path):
    client, scripted, transport = start_fleet(tmp_path)
    yield client, scripted
    transport.close()


def _run(client, goal: MissionGoal) -> MissionResult:
    handle = client.send_goal(goal)
    assert handle.wait(30.0)
    outcome = handle.result(timeout=5.0)
    assert outcome.status is GoalStatus.SUCCEEDED, outcome.reason
    return outcome.result


def test_stations_are_asked_for_the_fruits_ruled_out_alone(harvest) -> None:
    client, scripted = harvest
    result = _run(client, MissionGoal(kind="harvest", system="irm", tree_ids=["tree1"],
                                      sides="both"))
    assert result.stops[0].outcomes == OUTCOMES
    assert scripted.asked[0] == ["ruled_out", "no_grasp"]
    assert scripted.viewed == []  # the fixed tour of both lanes looks from its far stops


def test_one_lane_irm_looks_from_this_lanes_view_stations_at_once_and_the_others_on_the_way_back(
        harvest) -> None:
    client, scripted = harvest
    result = _run(client, MissionGoal(kind="harvest", system="irm", tree_ids=["tree1", "tree2"],
                                      sides="lane"))
    assert scripted.viewed == ["tree1", "tree2"]
    visits = [(s.tree_id, s.side, s.station) for s in result.stops]
    assert visits == [("tree1", "lane", False), ("tree1", "lane", True),
                      ("tree2", "lane", False), ("tree2", "lane", True),
                      ("tree2", "far", True), ("tree1", "far", True)]
    goals = scripted.goals
    assert [g.new_tree for g in goals] == [True, False, True, False, True, True]
    assert [g.tree_id for g in goals] == [tree for tree, _, _ in visits]  # each says which
    assert [g.views for g in goals] == [None, [4, 1], None, [4, 1], [4, 1], [4, 1]]
    # every harvest's ruled-out fruits get stations, from a view station in its own lane
    assert len(scripted.asked) == 6


@pytest.mark.parametrize("system", ["basic", "rm"])
def test_the_baselines_stay_at_the_nominal_stops(harvest, system: str) -> None:
    client, scripted = harvest
    result = _run(client, MissionGoal(kind="harvest", system=system, tree_ids=["tree1"],
                                      sides="lane"))
    assert [s.station for s in result.stops] == [False]
    assert scripted.viewed == [] and scripted.asked == []
