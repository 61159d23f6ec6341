"""The state buffer places an image with the nearest state in sim time, or refuses."""

from __future__ import annotations

from dataclasses import dataclass

from services.perception.states import StateBuffer


@dataclass(frozen=True)
class State:
    sim_time: float


def test_the_nearest_state_within_the_skew_is_chosen() -> None:
    states: StateBuffer[State] = StateBuffer(size=10)
    for t in (1.0, 1.04, 1.08, 1.12):
        states.put(State(t))
    assert states.at(1.07, 0.1) == State(1.08)
    assert states.at(1.5, 0.1) is None
    assert StateBuffer().at(1.0, 1.0) is None


def test_a_clock_that_went_back_means_a_restarted_simulator() -> None:
    states: StateBuffer[State] = StateBuffer()
    states.put(State(50.0))
    states.put(State(0.04))
    assert states.at(50.0, 0.1) is None and states.at(0.0, 0.1) == State(0.04)
