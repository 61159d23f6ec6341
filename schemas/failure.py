"""Why something failed, for programs: the `code` beside every failure's text, which is for people.

A program that acts on a failure (retries it, plans around it) matches the code, never the text:
the text may be reworded, shortened or quoted inside another failure's text. What the harvest
chose not to attempt is no failure: its reason is a `schemas.harvest.SkipReason`.
"""

from __future__ import annotations

from enum import StrEnum


class FailureCode(StrEnum):
    NO_REPLY = "no_reply"  # nobody answered a query: no queryable on the key (yet, or any more)
    TIMEOUT = "timeout"  # a reply or a goal did not come within its time limit
    BAD_REQUEST = "bad_request"  # a request did not decode, or reused a goal id
    BAD_REPLY = "bad_reply"  # a reply came that does not decode as the message asked for
    INTERNAL = "internal"  # an executor failed unexpectedly (a bug: its log says more)
    RATE_LIMITED = "rate_limited"  # the simulator's camera was asked again too soon
    BUSY = "busy"  # an action server was running another goal
    INVALID_GOAL = "invalid_goal"  # an action server's validator refused the goal
    UNKNOWN_GOAL = "unknown_goal"  # an action server does not know the goal (it restarted)
    SERVER_LOST = "server_lost"  # an action client lost the server running its goal
    SIM_RESTARTED = "sim_restarted"  # the simulator restarted under a goal
    NO_BASE_STATE = "no_base_state"  # no base state from the localiser (yet, or for too long)
    NOT_REACHABLE = "not_reachable"  # a navigation goal off the map, blocked, or with no path
    LOST_FROM_VIEW = "lost_from_view"  # the camera saw no fruit where it looked on the approach
