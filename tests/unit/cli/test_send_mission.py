"""`orchard run` sends the mission again only while nobody answers (the executor may still be
joining the fabric); a refusal ends it at once."""

from __future__ import annotations

import pytest

from cli.errors import FleetError
from cli.mission_client import _send_with_retry
from fabric.action import GoalRejected
from schemas.failure import FailureCode
from schemas.mission import MissionGoal


class Executor:
    """A mission client whose first `refusals` goals are refused with `code`."""

    def __init__(self, refusals: int, code: FailureCode | None) -> None:
        self._refusals, self._code = refusals, code
        self.sent = 0

    def send_goal(self, goal: MissionGoal, on_feedback, timeout: float) -> str:
        self.sent += 1
        if self.sent <= self._refusals:
            raise GoalRejected("orchard/r/control/mission/_action/send_goal: no reply within "
                               "2.0 s", self._code)
        return "handle"


def test_a_goal_nobody_answered_is_sent_again() -> None:
    executor = Executor(refusals=2, code=FailureCode.NO_REPLY)
    assert _send_with_retry(executor, MissionGoal(), None, tries=3) == "handle"
    assert executor.sent == 3


@pytest.mark.parametrize("code", [FailureCode.INVALID_GOAL, FailureCode.TIMEOUT, None])
def test_any_other_refusal_ends_the_run_at_once(code: FailureCode | None) -> None:
    """Even one whose text says "no reply": the code decides, not the words."""
    executor = Executor(refusals=1, code=code)
    with pytest.raises(FleetError, match=r"the mission was not accepted: .*no reply"):
        _send_with_retry(executor, MissionGoal(), None, tries=3)
    assert executor.sent == 1
