"""The mission's journal: written after each part of the tour, and a mission a crash cut short
goes on from it (`resume`), skipping what it did, adopting the harvest goal it left in flight,
and reporting one mission (in-memory fabric, scripted services)."""

from __future__ import annotations

import threading
import time

import pytest

from fabric.action import ActionClient, GoalRejected
from fabric.node import Node
from schemas.action import GoalStatus
from schemas.canopy import CanopyQuery, CanopyReport
from schemas.geometry import Pose2D
from schemas.harvest import HarvestFeedback, HarvestGoal, HarvestResult
from schemas.mission import MissionGoal, StopReport
from services.control import journal as journal_module
from services.control.journal import InFlight, Journal, Ledger, read_journal, write_journal
from tests.unit.services.control.test_stations import (
    OUTCOMES,
    ScriptedHarvest,
    _run,
    start_fleet,
)

HARVEST = MissionGoal(kind="harvest", system="rm", tree_ids=["tree1", "tree2"], sides="lane")


def _journaled_fleets(tmp_path, make_harvest):
    """`start()` a fleet that journals to one path (again: the executor restarted), and the
    path; every fleet started is closed after the test."""
    journal = tmp_path / "run" / "mission-journal.json"
    transports = []

    def start():
        client, harvest, transport = start_fleet(tmp_path, make_harvest,
                                                 journal_path=str(journal))
        transports.append(transport)
        return client, harvest

    yield start, journal
    for transport in transports:
        transport.close()


@pytest.fixture
def fleet(tmp_path):
    yield from _journaled_fleets(tmp_path, ScriptedHarvest)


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
        self.release, self.arrived = threading.Event(), threading.Event()

    def _harvest(self, goal) -> HarvestResult:
        self.arrived.set()
        self.release.wait(10)
        return super()._harvest(goal)


def test_a_resumed_mission_adopts_the_harvest_its_last_executor_left_running(tmp_path) -> None:
    """Once: the next tree's harvest is sent as any other."""
    three = HARVEST.model_copy(update={"tree_ids": ["tree1", "tree2", "tree3"]})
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
        write_journal(path, Journal(goal=three, done=["lane:tree1"], stops=[tree1],
                                    in_flight=InFlight(goal_id=orphan.goal_id, goal=sent,
                                                       report=tree1.model_copy(update={
                                                           "tree_id": "tree2"}))))
        threading.Timer(0.5, harvest.release.set).start()
        result = _run(client, MissionGoal(resume=True))
    finally:
        harvest.release.set()
        transport.close()
    assert harvest.goals[0] == sent and len(harvest.goals) == 2  # adopted, not sent again
    assert harvest.goals[1].tree_id == "tree3" and not harvest.goals[1].retry
    assert [s.tree_id for s in result.stops] == ["tree1", "tree2", "tree3"]
    assert result.stops[1].outcomes == OUTCOMES  # the adopted goal's outcomes, reported
    journal = read_journal(path)
    assert journal is not None and journal.finished and journal.in_flight is None


IRM = MissionGoal(kind="harvest", system="irm", tree_ids=["tree1", "tree2"], sides="lane")


class CanopyHarvest(ScriptedHarvest):
    """ScriptedHarvest that also answers perception's canopy record, keeping each query."""

    def __init__(self, node) -> None:
        super().__init__(node)
        self.canopy: list[CanopyQuery] = []
        node.serve(node.keys.canopy, CanopyQuery, self._on_canopy)

    def _on_canopy(self, query: CanopyQuery) -> CanopyReport:
        self.canopy.append(query)
        return CanopyReport(header=self._node.header(self._node.keys.canopy), trees=[])


@pytest.fixture
def irm_fleet(tmp_path):
    yield from _journaled_fleets(tmp_path, CanopyHarvest)


def _lane_report(tree_id: str) -> StopReport:
    return StopReport(tree_id=tree_id, target=Pose2D(x=0.0, y=0.0, yaw=0.0), reached=True,
                      position_error_m=0.01, yaw_error_deg=0.2, sim_seconds=12.0)


def test_a_one_lane_irm_mission_journals_each_trees_views_on_the_way_back(irm_fleet) -> None:
    start, path = irm_fleet
    client, harvest = start()
    _run(client, IRM)
    journal = read_journal(path)
    assert journal is not None and journal.finished
    # the lane's stops in order, then each tree's far views in reverse order
    assert journal.done == ["lane:tree1", "lane:tree2", "views:tree2", "views:tree1"]
    assert [q.reset for q in harvest.canopy] == [True, False]  # a new mission starts empty


def test_a_one_lane_irm_mission_resumed_after_a_lane_part_still_looks_back_at_that_tree(
        irm_fleet) -> None:
    """tree1's lane part was done, not its far views: the resumed mission asks for tree1's view
    stations again and looks from its far one on the way back, after tree2's."""
    start, path = irm_fleet
    tree1 = _lane_report("tree1")
    write_journal(path, Journal(goal=IRM, done=["lane:tree1"], stops=[tree1]))
    client, harvest = start()
    result = _run(client, MissionGoal(resume=True))
    assert harvest.viewed == ["tree1", "tree2"]
    visits = [(s.tree_id, s.side, s.station) for s in result.stops]
    assert visits == [("tree1", "lane", False),  # the journal's report
                      ("tree2", "lane", False), ("tree2", "lane", True),
                      ("tree2", "far", True), ("tree1", "far", True)]
    assert result.stops[0] == tree1 and result.system == "irm"
    # tree2's nominal harvest and its far view perceive afresh, its lane view goes on
    assert [g.new_tree for g in harvest.goals] == [True, False, True, True]
    assert [q.reset for q in harvest.canopy] == [False]  # the record of the first run stays
    journal = read_journal(path)
    assert journal is not None and journal.finished
    assert journal.done == ["lane:tree1", "lane:tree2", "views:tree2", "views:tree1"]


def test_a_one_lane_irm_mission_resumed_on_the_way_back_looks_only_where_it_had_not(
        irm_fleet) -> None:
    start, path = irm_fleet
    write_journal(path, Journal(goal=IRM, done=["lane:tree1", "lane:tree2", "views:tree2"],
                                stops=[_lane_report("tree1"), _lane_report("tree2")]))
    client, harvest = start()
    result = _run(client, MissionGoal(resume=True))
    assert harvest.viewed == ["tree1"]  # tree2's views were done
    assert [(s.tree_id, s.side, s.station) for s in result.stops[2:]] == [("tree1", "far", True)]
    assert len(result.stops) == 3
    assert [(g.new_tree, g.views) for g in harvest.goals] == [(True, [4, 1])]
    journal = read_journal(path)
    assert journal is not None and journal.finished
    assert journal.done == ["lane:tree1", "lane:tree2", "views:tree2", "views:tree1"]


def test_a_resumed_mission_adds_its_time_to_the_journals(fleet) -> None:
    start, path = fleet
    write_journal(path, Journal(goal=HARVEST, done=["lane:tree1"], stops=[_lane_report("tree1")],
                                sim_seconds=40.0, wall_seconds=8.0))
    client, _ = start()
    result = _run(client, MissionGoal(resume=True))
    # no clock is published: the sim time stays, the wall time grows by this run's
    assert result.sim_seconds == 40.0
    assert 8.0 <= result.wall_seconds < 8.0 + 30.0


def test_a_file_that_is_not_a_journal_is_an_error_naming_it(tmp_path) -> None:
    path = tmp_path / "mission-journal.json"
    path.write_text("{}")  # one error: the goal is missing
    with pytest.raises(ValueError) as caught:
        read_journal(path)
    assert str(caught.value) == f"{path}: not a mission journal (1 errors)"


def test_a_journal_is_written_where_no_directory_is_yet_and_reads_back(tmp_path) -> None:
    path = tmp_path / "runs" / "first" / "mission-journal.json"
    journal = Journal(goal=HARVEST, done=["lane:tree1"], stops=[_lane_report("tree1")],
                      sim_seconds=3.5, wall_seconds=1.25)
    write_journal(path, journal)
    assert read_journal(path) == journal
    assert [p.name for p in path.parent.iterdir()] == ["mission-journal.json"]


def test_a_crash_mid_write_leaves_the_last_journal(tmp_path, monkeypatch) -> None:
    path = tmp_path / "mission-journal.json"
    first = Journal(goal=HARVEST, done=["lane:tree1"])
    write_journal(path, first)

    def crash(*_) -> None:
        raise OSError("killed mid-write")

    monkeypatch.setattr("services.control.journal.os.replace", crash)
    with pytest.raises(OSError, match="killed mid-write"):
        write_journal(path, Journal(goal=HARVEST, done=["lane:tree1", "lane:tree2"]))
    assert read_journal(path) == first


def test_a_one_lane_irm_mission_resumed_after_both_lane_parts_looks_back_at_both_trees(
        irm_fleet) -> None:
    """Neither tree's far views were done: both are looked from on the way back, tree2's
    first."""
    start, path = irm_fleet
    write_journal(path, Journal(goal=IRM, done=["lane:tree1", "lane:tree2"],
                                stops=[_lane_report("tree1"), _lane_report("tree2")]))
    client, harvest = start()
    result = _run(client, MissionGoal(resume=True))
    assert harvest.viewed == ["tree1", "tree2"]
    assert [(s.tree_id, s.side, s.station) for s in result.stops[2:]] == [
        ("tree2", "far", True), ("tree1", "far", True)]
    journal = read_journal(path)
    assert journal is not None and journal.done[2:] == ["views:tree2", "views:tree1"]


class TwoFarViews(CanopyHarvest):
    """Two view stations in the other lane for each tree, none in this one; the mission is
    canceled (by `cancel`) while the first far view is harvested."""

    cancel = None

    def _on_view_stations(self, request):
        plan = super()._on_view_stations(request)
        far = plan.stations[0]
        twice = [far, far.model_copy(update={"pose": far.pose.model_copy(
            update={"x": far.pose.x + 0.4})})]
        return plan.model_copy(update={"stations": twice})

    def _harvest(self, goal) -> HarvestResult:
        if len(self.goals) == 2 and self.cancel is not None:  # tree2's first far view
            self.cancel()
        return super()._harvest(goal)


def test_a_mission_canceled_at_a_far_view_looks_from_no_other(tmp_path) -> None:
    client, harvest, transport = start_fleet(tmp_path, TwoFarViews)
    try:
        handle = client.send_goal(IRM)
        harvest.cancel = handle.cancel
        assert handle.wait(30.0)
        outcome = handle.result(timeout=5.0)
    finally:
        transport.close()
    assert outcome.status is GoalStatus.CANCELED, outcome.reason
    assert [g.new_tree for g in harvest.goals] == [True, True, True]  # tree1, tree2, one view
    # the mission's report up to the cancel: the view harvested before it included
    assert [(s.tree_id, s.side, s.station) for s in outcome.result.stops] == [
        ("tree1", "lane", False), ("tree2", "lane", False), ("tree2", "far", True)]


def test_the_journal_of_a_mission_under_way_is_not_finished_and_holds_the_goal_in_flight(
        tmp_path) -> None:
    path = tmp_path / "run" / "mission-journal.json"
    client, harvest, transport = start_fleet(tmp_path, HeldHarvest, journal_path=str(path))
    try:
        handle = client.send_goal(HARVEST)
        deadline = time.monotonic() + 10.0
        while not harvest.arrived.is_set() and time.monotonic() < deadline:
            time.sleep(0.02)
        during = read_journal(path)
        harvest.release.set()
        assert handle.wait(30.0)
    finally:
        harvest.release.set()
        transport.close()
    assert during is not None and not during.finished and during.done == []
    assert during.in_flight is not None and during.in_flight.goal.tree_id == "tree1"


def test_the_ledger_adds_the_time_spent_to_the_journals_to_the_millisecond(monkeypatch) -> None:
    clock = {"sim": 10.0, "wall": 100.0}
    monkeypatch.setattr(journal_module.time, "monotonic", lambda: clock["wall"])
    ledger = Ledger(Journal(goal=HARVEST, sim_seconds=40.0, wall_seconds=8.0), None,
                    lambda: clock["sim"])
    clock.update(sim=12.34567, wall=103.21049)
    ledger.record("lane:tree1")
    assert ledger.journal.sim_seconds == 42.346  # 40 + 2.34567, to the millisecond
    assert ledger.journal.wall_seconds == 11.210  # 8 + 3.21049
    assert ledger.journal.done == ["lane:tree1"] and not ledger.journal.finished
