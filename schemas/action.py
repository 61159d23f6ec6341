"""The ROS 2 action pattern (goal, feedback, result, cancel, status) as Zenoh messages.

A goal and a cancel are queries answered at once (accepted or rejected, with a reason); feedback,
results and status are published so that any number of observers, the recorder among them, see them.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Generic, TypeVar

from pydantic import Field

from schemas.base import Message, Strict
from schemas.failure import FailureCode

GoalT = TypeVar("GoalT")
FeedbackT = TypeVar("FeedbackT")
ResultT = TypeVar("ResultT")

GoalId = str
ACTIVE_GOAL = "*"  # a CancelRequest for this id cancels whatever goal the server is running


class GoalStatus(StrEnum):
    ACCEPTED = "accepted"
    EXECUTING = "executing"
    CANCELING = "canceling"
    SUCCEEDED = "succeeded"
    ABORTED = "aborted"
    CANCELED = "canceled"

    @property
    def terminal(self) -> bool:
        return self in (GoalStatus.SUCCEEDED, GoalStatus.ABORTED, GoalStatus.CANCELED)


class GoalRequest(Message, Generic[GoalT]):
    goal_id: GoalId = Field(min_length=1, max_length=64)
    goal: GoalT


class GoalResponse(Message):
    goal_id: GoalId
    accepted: bool
    reason: str = ""
    code: FailureCode | None = Field(default=None, description="Why it was rejected, for "
                                     "programs (reason says it for people); None if accepted")


class CancelRequest(Message):
    goal_id: GoalId


class CancelResponse(Message):
    goal_id: GoalId
    accepted: bool
    reason: str = ""


class ResultRequest(Message):
    goal_id: GoalId


class ActionFeedback(Message, Generic[FeedbackT]):
    goal_id: GoalId
    feedback: FeedbackT


class ActionResult(Message, Generic[ResultT]):
    goal_id: GoalId
    status: GoalStatus
    result: ResultT | None = None
    reason: str = ""
    code: FailureCode | None = Field(default=None, description="Why it failed, for programs "
                                     "(reason says it for people); None if nothing failed")


class GoalInfo(Strict):
    goal_id: GoalId
    status: GoalStatus


class ActionStatus(Message):
    """Every goal the server still remembers, published on each transition."""

    goals: list[GoalInfo]
