"""The mission's journal: written after each part of the tour, and a mission a crash cut short
goes on from it (`resume`), skipping what it did, adopting the harvest goal it left in flight,
and reporting one mission (in-memory fabric, scripted services)."""

from __future__ import annotations

import threading

import pytest

from fabric.action import ActionClient, GoalRejected
from fabric.node import Node
from schemas.geometry import Pose2D
from schemas.harvest import HarvestFeedback, HarvestGoal, HarvestResult
from schemas.mission import MissionGoal, StopReport
from services.control.journal import InFlight, Journal, read_journal, write_journal
from tests.unit.services.control.test_stations import (
    OUTCOMES,
    ScriptedHarvest,
    _run,
    start_fleet,
)

HARVEST = MissionGoal(kind="harvest", system="rm", tree_ids=["tree1", "tree2"], sides="lane")


@pytest.fixture
def fleet(tmp_path):
    journal = tmp_path / "run" / "mission-journal.json"
    transports = []

    def start():
        client, harvest, transport = start_fleet(tmp_path, ScriptedHarvest,
                                                 journal_path=str(journal))
        transports.append(transport)
        return client, harvest

    yield start, journal
    for transport in transports:
        transport.close()


def test_the_journal_holds_each_part_done_and_the_finished_mission(fleet) -> None:
    start, path = fleet
    client, _ = start()
    result = _run(client, HARVEST)
    journal = read_journal(path)
    assert journal is not None and journal.finished and journal.goal == HARVEST
    assert journal.done == ["lane:tree1", "lane:tree2"]
    assert journal.stops == result.stops


def test_a_mission_cut_short_goes_on_from_its_journal_as_one_mission(fleet) -> None:
    start, path = fleet
    tree1 = StopReport(tree_id="tree1", target=Pose2D(x=0.0, y=0.0, yaw=0.0), reached=True,
                       position_error_m=0.01, yaw_error_deg=0.2, sim_seconds=12.0)
    write_journal(path, Journal(goal=HARVEST, done=["lane:tree1"], stops=[tree1],
                                sim_seconds=40.0, wall_seconds=8.0))
    client, harvest = start()  # the executor restarted
    result = _run(client, MissionGoal(resume=True))
    assert [s.tree_id for s in result.stops] == ["tree1", "tree2"]
    assert result.stops[0] == tree1  # the journal's report, not a second visit
    assert len(harvest.goals) == 1  # only tree2 was harvested now
    assert harvest.goals[0].system == "rm"  # the journal's system, not the resume's default
    assert result.sim_seconds >= 40.0 and result.kind == "harvest" and result.system == "rm"
    journal = read_journal(path)
    assert journal is not None and journal.finished and journal.done == ["lane:tree1",
                                                                         "lane:tree2"]


def test_nothing_to_resume_is_refused(fleet) -> None:
    start, _ = fleet
    client, _ = start()
    with pytest.raises(GoalRejected, match="no mission to resume"):
        client.send_goal(MissionGoal(resume=True))
    _run(client, HARVEST)
    with pytest.raises(GoalRejected, match="no mission to resume"):  # it finished
        client.send_goal(MissionGoal(resume=True))


class HeldHarvest(ScriptedHarvest):
    """Holds every harvest goal until `release` is set, as a pick takes its time."""

    def __init__(self, node) -> None:
        super().__init__(node)
        self.release = threading.Event()

    def _harvest(self, goal) -> HarvestResult:
        self.release.wait(10)
        return super()._harvest(goal)


def test_a_resumed_mission_adopts_the_harvest_its_last_executor_left_running(tmp_path) -> None:
    path = tmp_path / "run" / "mission-journal.json"
    client, harvest, transport = start_fleet(tmp_path, HeldHarvest, journal_path=str(path))
    try:
        # the executor before this one sent tree2's harvest, then died: the goal runs on
        old = ActionClient(Node("old_control", "r", transport), client._node.keys.harvest,
                           HarvestGoal, HarvestFeedback, HarvestResult)
        sent = HarvestGoal(system="rm", tree_id="tree2", new_tree=True)
        orphan = old.send_goal(sent)
        tree1 = StopReport(tree_id="tree1", target=Pose2D(x=0.0, y=0.0, yaw=0.0),
                           reached=True, position_error_m=0.01, yaw_error_deg=0.2,
                           sim_seconds=12.0)
        write_journal(path, Journal(goal=HARVEST, done=["lane:tree1"], stops=[tree1],
                                    in_flight=InFlight(goal_id=orphan.goal_id, goal=sent,
                                                       report=tree1.model_copy(update={
                                                           "tree_id": "tree2"}))))
        threading.Timer(0.5, harvest.release.set).start()
        result = _run(client, MissionGoal(resume=True))
    finally:
        harvest.release.set()
        transport.close()
    assert harvest.goals == [sent]  # adopted, not sent again
    assert [s.tree_id for s in result.stops] == ["tree1", "tree2"]
    assert result.stops[1].outcomes == OUTCOMES  # the adopted goal's outcomes, reported
    journal = read_journal(path)
    assert journal is not None and journal.finished and journal.in_flight is None
