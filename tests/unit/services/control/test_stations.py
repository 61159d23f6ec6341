"""irm: the mission executor asks for stations for the fruits the reachability map ruled out from
the nominal stop (code below_threshold), and for no others (in-memory fabric, scripted services).
"""

from __future__ import annotations

import pytest

from fabric.action import ActionClient, ActionServer
from fabric.memory import MemoryTransport
from fabric.node import Node
from schemas.action import GoalStatus
from schemas.failure import FailureCode
from schemas.geometry import Twist2D, Vector3
from schemas.harvest import (
    FruitOutcome,
    HarvestFeedback,
    HarvestGoal,
    HarvestResult,
    StationPlan,
    StationRequest,
)
from schemas.mission import MissionFeedback, MissionGoal, MissionResult
from schemas.sim import BaseState
from services.control.config import ControlConfig
from services.control.node import ControlService
from services.sim.worldgen import generate_world
from tests.unit.services.control.test_mission_faults import ScriptedNavigation


def _skipped(fruit_id: str, reason: str, code: FailureCode | None) -> FruitOutcome:
    return FruitOutcome(fruit_id=fruit_id, outcome="skipped", reason=reason, code=code,
                        position_map=Vector3(x=3.5, y=0.0, z=1.5))


OUTCOMES = [
    _skipped("ruled_out", "CRS 0.100 below the 40th percentile (0.300)",
             FailureCode.BELOW_THRESHOLD),
    _skipped("too_far", "outside the workspace (1.40 m from the shoulder, boundary 1.10 m)",
             FailureCode.OUTSIDE_WORKSPACE),
    _skipped("text_only", "CRS 0.200 below the 40th percentile (0.300)", None),
    FruitOutcome(fruit_id="picked", outcome="harvested", position_map=Vector3(x=3.5, y=0.0,
                                                                             z=1.2)),
]


class ScriptedHarvest:
    """Answers every harvest goal with OUTCOMES, and every station request with no station."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self.asked: list[list[str]] = []
        self._server = ActionServer(node, node.keys.harvest, HarvestGoal, HarvestFeedback,
                                    HarvestResult, lambda _: HarvestResult(outcomes=OUTCOMES,
                                                                           sim_seconds=1.0))
        node.serve(node.keys.stations, StationRequest, self._on_stations)

    def _on_stations(self, request: StationRequest) -> StationPlan:
        self.asked.append([f.id for f in request.fruits])
        return StationPlan(header=self._node.header(self._node.keys.stations), stations=[],
                           unreachable=[f.id for f in request.fruits])


@pytest.fixture
def harvest(tmp_path):
    world = tmp_path / "w.json"
    world.write_text(generate_world(2).model_dump_json())
    transport = MemoryTransport()
    nodes = {name: Node(name, "r", transport)
             for name in ("sim", "navigation", "perception", "harvest")}
    ControlService(Node("control", "r", transport),
                   ControlConfig(world=str(world), look_at_stops=False))
    ScriptedNavigation(nodes["navigation"], failures=0, reason="", code=None)
    scripted = ScriptedHarvest(nodes["harvest"])
    for node in nodes.values():
        node.announce()
    sim = nodes["sim"]
    sim.publish(sim.keys.base_state, BaseState, sim_time=0.0,
                pose=generate_world(2).robot_start, velocity=Twist2D(linear=0.0, angular=0.0))
    client = ActionClient(Node("cli", "r", transport), sim.keys.mission, MissionGoal,
                          MissionFeedback, MissionResult)
    yield client, scripted
    transport.close()


def test_stations_are_asked_for_the_fruits_below_the_threshold_alone(harvest) -> None:
    client, scripted = harvest
    handle = client.send_goal(MissionGoal(kind="harvest", system="irm", tree_ids=["tree1"]))
    assert handle.wait(30.0)
    outcome = handle.result(timeout=5.0)
    assert outcome.status is GoalStatus.SUCCEEDED, outcome.reason
    assert outcome.result.stops[0].outcomes == OUTCOMES
    assert scripted.asked == [["ruled_out"]]
