"""A harvest goal's mission time: motion and planning as measured, plus the fixed costs."""

from __future__ import annotations

import pytest

from services.harvest.config import HarvestConfig
from services.harvest.mission_clock import MissionClock


def test_each_step_adds_its_motion_planning_grips_and_captures() -> None:
    clock = MissionClock(HarvestConfig(world="unused.json", grip_cost_s=0.5, capture_cost_s=0.2))
    assert clock.add(3.0, 0.25, grips=2) == pytest.approx(4.25)  # 3 + 0.25 + 2 x 0.5
    assert clock.add(0.0, 0.0, grips=0, captures=3) == pytest.approx(0.6)  # 3 x 0.2
    assert clock.total == pytest.approx(4.85)


def test_the_planning_is_kept_apart_and_the_result_carries_both() -> None:
    clock = MissionClock(HarvestConfig(world="unused.json", grip_cost_s=0.5, capture_cost_s=0.2))
    clock.add(3.0, 0.25, grips=2)
    clock.add(1.5, 1.125, grips=0, captures=1)
    assert clock.compute == pytest.approx(1.375)  # 0.25 + 1.125: planning alone
    result = clock.result([])
    # 3 + 0.25 + 1 and 1.5 + 1.125 + 0.2: 7.075 in all, 1.375 of it planning
    assert (result.sim_seconds, result.compute_seconds) == (7.075, 1.375)
