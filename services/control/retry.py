"""When the mission executor sends a stop's navigation or harvest goal again: the goal met a
restart (of navigation or the harvest service, of perception or the simulator under them), and
the same goal can succeed once the restarted service is back and has heard from the simulator.
Decided on the failure's code, never its text.
"""

from __future__ import annotations

from typing import NamedTuple

from schemas.action import GoalStatus
from schemas.failure import FailureCode

RESTARTS = frozenset({
    # the server runs a goal nobody waits for: one a crashed executor sent before it restarted
    # (the executor is the only client), canceled first (`orphaned`)
    FailureCode.BUSY,
    FailureCode.SERVER_LOST,  # navigation stopped, or answers but forgot the goal: it restarted
    FailureCode.SIM_RESTARTED,  # the simulator restarted under the goal
    FailureCode.NO_REPLY,  # nobody took the goal: navigation not back on the fabric yet
    # no base state yet (a restarted navigation), or for longer than navigation waits (a
    # restarting simulator, while it builds the world)
    FailureCode.NO_BASE_STATE,
})
SETTLE_S = 0.5  # after a restarted service's token is back, before the goal goes again


class Drive(NamedTuple):
    """How a stop's navigation goal ended, or why it was not taken."""

    status: GoalStatus
    reason: str = ""
    code: FailureCode | None = None
    settled_sim_s: float | None = None  # the sim time of the state the goal ended on


def orphaned(code: FailureCode | None) -> bool:
    """Whether the refusal says a goal of an executor that crashed still runs."""
    return code is FailureCode.BUSY


def met_a_restart(drive: Drive) -> bool:
    """Whether the stop's goal may be sent again, once the restarted service is back."""
    return drive.status is GoalStatus.ABORTED and drive.code in RESTARTS


# A harvest also meets a restart as a goal its restarted server does not know, and as a query
# to perception or the simulator that went unanswered while they came back.
HARVEST_RESTARTS = RESTARTS | {FailureCode.UNKNOWN_GOAL, FailureCode.TIMEOUT}


def harvest_met_a_restart(code: FailureCode | None) -> bool:
    """Whether a stop's harvest that ended with `code` may be sent again."""
    return code in HARVEST_RESTARTS
