"""What tells a goal that its simulator restarted: a new token, or a clock that went back."""

from __future__ import annotations

from schemas.navigation import SIM_RESTARTED
from services.navigation.restarts import SimStarts, restart_reason


def test_the_same_simulator_stepping_on_is_no_restart() -> None:
    assert restart_reason(30.0, 30.04, new_token=False) is None
    assert restart_reason(30.0, 30.0, new_token=False) is None  # the same step again


def test_a_clock_gone_back_is_a_restart_and_says_from_when_to_when() -> None:
    assert restart_reason(30.0, 0.4, new_token=False) == (
        f"{SIM_RESTARTED}: its clock went back from 30.00 s to 0.40 s")
    assert restart_reason(30.0, 29.99, new_token=False) is not None  # one step back counts


def test_a_new_token_is_a_restart_even_with_the_clock_going_on() -> None:
    assert restart_reason(30.0, 30.04, new_token=True) == (
        f"{SIM_RESTARTED}: a new simulator announced itself during the goal")


def test_only_a_token_appearing_counts_as_a_start() -> None:
    starts = SimStarts()
    starts.on_liveliness("orchard/r/sim/alive", True)
    starts.on_liveliness("orchard/r/sim/alive", False)  # the old one going away
    starts.on_liveliness("orchard/r/sim/alive", True)
    assert starts.count == 2
