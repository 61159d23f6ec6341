"""A stop's harvest lost to a restart (of the harvest service, or perception or the simulator
under it) is sent again, perceiving afresh, a bounded number of times; one that fails for any
other reason is not, and the stop says its harvest was not performed (in-memory fabric,
scripted services)."""

from __future__ import annotations

import pytest

from fabric.action import Aborted
from fabric.node import Node
from schemas.failure import FailureCode
from schemas.harvest import HarvestResult
from schemas.mission import MissionGoal
from tests.unit.services.control.test_stations import ScriptedHarvest, _run, start_fleet


class FailingHarvest(ScriptedHarvest):
    """Aborts the first `failures` goals with `code`, then harvests as ScriptedHarvest."""

    def __init__(self, node: Node, failures: int, code: FailureCode | None) -> None:
        super().__init__(node)
        self.failures, self.code = failures, code

    def _harvest(self, goal) -> HarvestResult:
        if len(self.goals) < self.failures:
            self.goals.append(goal.goal)
            raise Aborted("lost the action server: harvest stopped", self.code)
        return super()._harvest(goal)


@pytest.fixture
def failing(tmp_path):
    transports = []

    def make(failures: int, code: FailureCode | None):
        client, server, transport = start_fleet(
            tmp_path, lambda node: FailingHarvest(node, failures, code))
        transports.append(transport)
        return client, server

    yield make
    for transport in transports:
        transport.close()


@pytest.mark.parametrize("code", [FailureCode.SERVER_LOST, FailureCode.SIM_RESTARTED,
                                  FailureCode.NO_REPLY, FailureCode.UNKNOWN_GOAL])
def test_a_harvest_lost_to_a_restart_is_sent_again_and_perceives_afresh(failing, code) -> None:
    client, server = failing(failures=1, code=code)
    stop = _run(client, MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"],
                                    sides="lane")).stops[0]
    assert not stop.harvest_failed and stop.code is None, stop
    assert len(stop.outcomes) == 5
    assert len(server.goals) == 2 and server.goals[1].retry and not server.goals[0].retry


def test_harvest_retries_are_bounded_and_the_stop_says_its_harvest_failed(failing) -> None:
    client, server = failing(failures=10, code=FailureCode.SERVER_LOST)
    stop = _run(client, MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"],
                                    sides="lane")).stops[0]
    assert len(server.goals) == 3  # the default harvest_retries: 2
    assert stop.reached and stop.harvest_failed and stop.code is FailureCode.SERVER_LOST


@pytest.mark.parametrize("code", [None, FailureCode.INVALID_GOAL])
def test_a_harvest_that_failed_for_another_reason_is_not_sent_again(failing, code) -> None:
    client, server = failing(failures=1, code=code)
    stop = _run(client, MissionGoal(kind="harvest", system="rm", tree_ids=["tree1"],
                                    sides="lane")).stops[0]
    assert len(server.goals) == 1 and stop.harvest_failed and stop.code is code
