"""When the mission executor sends a stop's navigation or harvest goal again: the goal met a
restart (of navigation or the harvest service, of perception or the simulator under them), and
the same goal can succeed once the restarted service is back and has heard from the simulator.
Decided on the failure's code, never its text.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, NamedTuple, TypeVar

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

T = TypeVar("T")


class Drive(NamedTuple):
    """How a stop's navigation goal ended, or why it was not taken."""

    status: GoalStatus
    reason: str = ""
    code: FailureCode | None = None
    settled_sim_s: float | None = None  # the sim time of the state the goal ended on
    compute_s: float = 0.0  # of the drive's sim time, what passed while its path was planned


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


@dataclass(frozen=True)
class Resend(Generic[T]):
    """How one kind of goal is sent again: what says it met a restart, which services must be
    back first, and what it ends as when they are not, or when the mission is canceled."""

    what: str  # for the log
    retries: int
    restarted: Callable[[T], bool]
    code: Callable[[T], FailureCode | None]
    reason: Callable[[T], str]
    services: tuple[str, ...]
    gone: Callable[[T, str], T]  # its end when `service` did not come back
    canceled: Callable[[T], T]  # its end when the mission was canceled while it waited


@dataclass(frozen=True)
class Fleet:
    """What sending again waits on: a service's liveliness token, an orphan's cancel."""

    wait_alive: Callable[[str], bool]
    cancel_orphan: Callable[[], None]
    canceled: threading.Event


def send_until_done(policy: Resend[T], send: Callable[[int], T], fleet: Fleet,
                    warn: Callable[[str], None]) -> T:
    """`send(attempt)` until its outcome met no restart, the retries are spent or the mission
    is canceled; before each new attempt an orphan is canceled, the services are waited for
    and the fleet is given `SETTLE_S` to settle."""
    attempt = 0
    while True:
        outcome = send(attempt)
        if not policy.restarted(outcome) or attempt == policy.retries:
            return outcome
        if fleet.canceled.is_set():
            return policy.canceled(outcome)
        warn(f"{policy.reason(outcome)}; sending {policy.what} again "
             f"({attempt + 1} of {policy.retries})")
        if orphaned(policy.code(outcome)):
            fleet.cancel_orphan()
        for service in policy.services:
            if not fleet.wait_alive(service):
                return policy.gone(outcome, service)
        if fleet.canceled.wait(SETTLE_S):
            return policy.canceled(outcome)
        attempt += 1
