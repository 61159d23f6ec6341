"""The retry policy (services/control/retry.py): which failure codes make a stop's navigation
goal, or its harvest, be sent again, checked code by code against the lists written out here
from the restarts each code stands for."""

from __future__ import annotations

import pytest

from schemas.action import GoalStatus
from schemas.failure import FailureCode
from services.control.retry import (
    Drive,
    harvest_met_a_restart,
    met_a_restart,
    orphaned,
)

# navigation (or the simulator under it) restarted: an orphaned goal, the server gone or
# forgetful, the simulator's clock gone back, nobody on the key yet, no base state yet
NAVIGATION_RESTARTS = [FailureCode.BUSY, FailureCode.SERVER_LOST, FailureCode.SIM_RESTARTED,
                       FailureCode.NO_REPLY, FailureCode.NO_BASE_STATE]
# a harvest meets those, and a goal its restarted server does not know, and a query to
# perception or the simulator unanswered while they came back
HARVEST_RESTARTS = [*NAVIGATION_RESTARTS, FailureCode.UNKNOWN_GOAL, FailureCode.TIMEOUT]
NOT_HARVEST_RESTARTS = [FailureCode.BAD_REQUEST, FailureCode.BAD_REPLY, FailureCode.INTERNAL,
                        FailureCode.RATE_LIMITED, FailureCode.INVALID_GOAL,
                        FailureCode.NOT_REACHABLE, FailureCode.LOST_FROM_VIEW]


def test_the_lists_here_name_every_failure_code_once() -> None:
    assert sorted(HARVEST_RESTARTS + NOT_HARVEST_RESTARTS) == sorted(FailureCode)


@pytest.mark.parametrize("code", HARVEST_RESTARTS)
def test_every_code_of_the_harvests_restart_set_sends_the_harvest_again(code) -> None:
    assert harvest_met_a_restart(code) is True


@pytest.mark.parametrize("code", [None, *NOT_HARVEST_RESTARTS])
def test_no_other_code_sends_the_harvest_again(code) -> None:
    assert harvest_met_a_restart(code) is False


@pytest.mark.parametrize("code", NAVIGATION_RESTARTS)
def test_an_aborted_drive_that_met_a_restart_is_sent_again(code) -> None:
    assert met_a_restart(Drive(GoalStatus.ABORTED, "restarted", code)) is True


@pytest.mark.parametrize("code", [None, FailureCode.UNKNOWN_GOAL, FailureCode.TIMEOUT,
                                  *NOT_HARVEST_RESTARTS])
def test_an_aborted_drive_for_another_reason_is_not_sent_again(code) -> None:
    """A navigation timeout is navigation's own verdict, not a restart (unlike a harvest's)."""
    assert met_a_restart(Drive(GoalStatus.ABORTED, "failed", code)) is False


@pytest.mark.parametrize("status", [GoalStatus.SUCCEEDED, GoalStatus.CANCELED])
def test_only_an_aborted_drive_is_sent_again(status) -> None:
    assert met_a_restart(Drive(status, "", FailureCode.SERVER_LOST)) is False


def test_only_busy_says_a_crashed_executors_goal_still_runs() -> None:
    assert orphaned(FailureCode.BUSY) is True
    assert [c for c in [None, *FailureCode] if orphaned(c)] == [FailureCode.BUSY]


def test_a_drive_says_nothing_beyond_its_status_unless_told() -> None:
    drive = Drive(GoalStatus.SUCCEEDED)
    assert (drive.reason, drive.code, drive.settled_sim_s) == ("", None, None)


def test_a_harvest_is_the_same_sent_again_and_another_where_it_asks_otherwise() -> None:
    """What a resumed mission adopts: the goal that asks the same of the same tree, sent again
    or not, from whatever base state; any other difference is another harvest."""
    from schemas.harvest import HarvestGoal
    from services.control.mission import same_harvest

    goal = HarvestGoal(system="rm", tree_id="tree2", fruit_ids=["f1"], views=[4, 1],
                       new_tree=True)
    assert same_harvest(goal, goal.model_copy(update={"retry": True, "base_after_sim_s": 9.0}))
    for field, other in (("system", "irm"), ("tree_id", "tree3"), ("fruit_ids", ["f2"]),
                         ("views", [1, 4]), ("new_tree", False)):
        assert not same_harvest(goal, goal.model_copy(update={field: other})), field
