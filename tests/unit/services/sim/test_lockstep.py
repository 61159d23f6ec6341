"""A follower in step with the simulator: its commands apply at their moment, the loop waits
for them, and a follower that went quiet does not hold the loop for long."""

from __future__ import annotations

import pytest

from services.sim.lockstep import Lockstep
from tests.clocks import FakeClock

LATENCY, TIMEOUT, QUIET = 0.01, 0.25, 0.5


def _lockstep() -> tuple[Lockstep, FakeClock, list[str]]:
    clock = FakeClock()
    return Lockstep(LATENCY, TIMEOUT, QUIET, clock=clock), clock, []


def test_a_followers_command_applies_at_its_state_plus_the_latency() -> None:
    lockstep, _, applied = _lockstep()
    lockstep.command(None, lambda: applied.append("stop"), sim_time=0.0)
    lockstep.command(1.00, lambda: applied.append("a"), sim_time=1.00)
    assert lockstep.engaged and applied == ["stop"]
    lockstep.apply_due(1.00)
    assert applied == ["stop"]
    lockstep.apply_due(1.01)
    assert applied == ["stop", "a"]


def test_the_loop_holds_at_the_moment_until_the_answer_comes() -> None:
    lockstep, clock, applied = _lockstep()
    lockstep.command(0.96, lambda: applied.append("old"), sim_time=0.96)
    lockstep.apply_due(0.97)
    lockstep.state_published(1.00)
    assert not lockstep.holds(1.00)  # one step before the moment: the loop steps on
    assert lockstep.holds(1.01)
    clock.now += 0.1
    assert lockstep.holds(1.01)  # still within the timeout
    lockstep.command(1.00, lambda: applied.append("new"), sim_time=1.01)
    assert not lockstep.holds(1.01)
    lockstep.apply_due(1.01)
    assert applied == ["old", "new"]


def test_a_quiet_follower_holds_the_loop_only_until_the_timeout() -> None:
    lockstep, clock, _ = _lockstep()
    lockstep.command(0.96, lambda: None, sim_time=0.96)
    lockstep.state_published(1.00)
    clock.now += TIMEOUT + 0.01
    assert not lockstep.holds(1.01) and lockstep.timeouts == 1
    assert not lockstep.holds(1.02)  # not waited for again


def test_a_late_answer_applies_at_once_and_a_stop_clears_what_waits() -> None:
    lockstep, _, applied = _lockstep()
    lockstep.command(1.00, lambda: applied.append("late"), sim_time=1.05)
    assert applied == ["late"]
    lockstep.command(1.04, lambda: applied.append("queued"), sim_time=1.04)
    lockstep.command(None, lambda: applied.append("stop"), sim_time=1.04)
    lockstep.apply_due(2.0)
    assert applied == ["late", "stop"] and not lockstep.engaged
    lockstep.state_published(1.08)  # not driven by a follower: nothing awaited
    assert not lockstep.holds(1.09)


@pytest.mark.parametrize("state_time", [0.5, 0.7])
def test_only_the_awaited_state_or_a_newer_one_releases_the_loop(state_time: float) -> None:
    lockstep, _, _ = _lockstep()
    lockstep.command(0.4, lambda: None, sim_time=0.4)
    lockstep.state_published(0.6)
    lockstep.command(state_time, lambda: None, sim_time=0.61)
    assert lockstep.holds(0.61) is (state_time < 0.6)


def test_a_follower_that_went_quiet_drives_no_more() -> None:
    lockstep, _, applied = _lockstep()
    lockstep.command(1.0, lambda: applied.append("a"), sim_time=1.0)
    assert lockstep.driving(1.0) and lockstep.driving(1.0 + QUIET)
    lockstep.state_published(1.5)
    assert not lockstep.driving(1.01 + QUIET)
    lockstep.apply_due(2.0)  # what it had queued is dropped with it
    assert applied == [] and not lockstep.holds(1.51)


def test_an_answer_to_a_state_not_yet_sent_counts_from_now() -> None:
    lockstep, _, applied = _lockstep()
    lockstep.command(50.0, lambda: applied.append("future"), sim_time=1.0)
    lockstep.command(1.0, lambda: applied.append("now"), sim_time=1.0)
    lockstep.apply_due(1.01)
    assert applied == ["future", "now"]  # neither waits for sim time 50
