"""Mission time of one harvest goal: what a robot spends on it (the arm's simulated motion, the
wall time of its own planning, and the fixed costs of each capture and gripper action), and of
that the planning alone (`compute`), which the robot spends standing."""

from __future__ import annotations

from schemas.harvest import FruitOutcome, HarvestResult
from services.harvest.config import HarvestConfig


class MissionClock:
    def __init__(self, config: HarvestConfig) -> None:
        self._config, self.total, self.compute = config, 0.0, 0.0

    def add(self, motion_s: float, compute_s: float, grips: int, captures: int = 0) -> float:
        """Count one step's seconds; those seconds."""
        seconds = (motion_s + compute_s + grips * self._config.grip_cost_s
                   + captures * self._config.capture_cost_s)
        self.total += seconds
        self.compute += compute_s
        return seconds

    def result(self, outcomes: list[FruitOutcome]) -> HarvestResult:
        """The goal's result, with the seconds counted so far."""
        return HarvestResult(outcomes=outcomes, sim_seconds=round(self.total, 3),
                             compute_seconds=round(self.compute, 3))
