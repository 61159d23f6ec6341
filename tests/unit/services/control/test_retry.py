"""The retry policy (services/control/retry.py): which failure codes make a stop's navigation
goal, or its harvest, be sent again, checked code by code against the lists written out here
from the restarts each code stands for; and how sending again goes, attempt by attempt."""

from __future__ import annotations

import threading

import pytest

from schemas.action import GoalStatus
from schemas.failure import FailureCode
from services.control import retry
from services.control.retry import (
    Drive,
    Fleet,
    Resend,
    harvest_met_a_restart,
    met_a_restart,
    orphaned,
    send_until_done,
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


class Sending:
    """`send_until_done` on outcomes that are strings: "restart N" met a restart at attempt N,
    anything else did not; what it sent, warned, waited for and canceled is kept."""

    def __init__(self, outcomes: list[str], code: FailureCode = FailureCode.NO_REPLY,
                 alive: bool = True) -> None:
        self.outcomes, self.sent, self.warned, self.waited = outcomes, [], [], []
        self.orphans = 0
        self.canceled = threading.Event()
        self.policy = Resend(
            what="the goal", retries=2, restarted=lambda o: o.startswith("restart"),
            code=lambda _: code, reason=lambda o: f"{o} happened", services=("sim", "nav"),
            gone=lambda o, service: f"{o}; {service} gone",
            canceled=lambda o: f"{o}; canceled")
        self._alive = alive

    def _wait_alive(self, service: str) -> bool:
        self.waited.append(service)
        return self._alive

    def _cancel_orphan(self) -> None:
        self.orphans += 1

    def run(self) -> str:
        def send(attempt: int) -> str:
            self.sent.append(attempt)
            return self.outcomes[attempt]

        fleet = Fleet(wait_alive=self._wait_alive, cancel_orphan=self._cancel_orphan,
                      canceled=self.canceled)
        return send_until_done(self.policy, send, fleet, self.warned.append)


@pytest.fixture(autouse=True)
def no_settling(monkeypatch):
    monkeypatch.setattr(retry, "SETTLE_S", 0.01)


def test_a_goal_that_keeps_meeting_restarts_is_sent_its_retries_and_once_more() -> None:
    sending = Sending(["restart 0", "restart 1", "restart 2", "never sent"])
    assert sending.run() == "restart 2"
    assert sending.sent == [0, 1, 2]
    assert sending.warned == ["restart 0 happened; sending the goal again (1 of 2)",
                              "restart 1 happened; sending the goal again (2 of 2)"]
    assert sending.waited == ["sim", "nav", "sim", "nav"] and sending.orphans == 0


def test_a_goal_that_met_no_restart_is_sent_once() -> None:
    sending = Sending(["done", "never sent"])
    assert sending.run() == "done" and sending.sent == [0] and sending.warned == []


def test_a_refusal_for_an_orphans_sake_cancels_the_orphan_before_sending_again() -> None:
    sending = Sending(["restart 0", "done"], code=FailureCode.BUSY)
    assert sending.run() == "done" and sending.orphans == 1


def test_a_service_that_does_not_come_back_ends_the_goal_naming_it() -> None:
    sending = Sending(["restart 0", "never sent"], alive=False)
    assert sending.run() == "restart 0; sim gone" and sending.sent == [0]


def test_a_mission_canceled_before_sending_again_ends_with_the_last_outcome() -> None:
    sending = Sending(["restart 0", "never sent"])
    sending.canceled.set()
    assert sending.run() == "restart 0; canceled" and sending.sent == [0]
    assert sending.warned == []


def test_a_mission_canceled_while_the_fleet_settles_ends_with_the_last_outcome() -> None:
    sending = Sending(["restart 0", "never sent"])
    sending._wait_alive = lambda service: (sending.canceled.set(), True)[1]
    assert sending.run() == "restart 0; canceled" and sending.sent == [0]
