"""Which state messages go out while the loop runs fast: a repeat only every period, a change at
once, everything when not thinning."""

from __future__ import annotations

from services.sim.still_states import StillStates


def test_a_repeat_goes_out_once_a_period_and_a_change_at_once() -> None:
    still = StillStates(period_s=0.5)
    sent = [t for t in (round(0.04 * i, 2) for i in range(30))
            if still.send("joints", (0.1, 0.2), t, thin=True)]
    assert sent == [0.0, 0.52, 1.04]
    assert still.send("joints", (0.1, 0.3), 1.08, thin=True)  # changed: at once
    assert not still.send("joints", (0.1, 0.3), 1.12, thin=True)
    assert still.send("base", (0.1, 0.3), 1.12, thin=True)  # each message on its own


def test_not_thinning_every_state_goes_out() -> None:
    still = StillStates(period_s=0.5)
    assert all(still.send("joints", (0.0,), 0.04 * i, thin=False) for i in range(10))
    assert not still.send("joints", (0.0,), 0.44, thin=True)  # the last went out at 0.36
