"""Mission time of one harvest goal: what a robot spends on it (the arm's simulated motion, the
wall time of its own planning, and the fixed costs of each capture and gripper action)."""

from __future__ import annotations

from services.harvest.config import HarvestConfig


class MissionClock:
    def __init__(self, config: HarvestConfig) -> None:
        self._config, self.total = config, 0.0

    def add(self, motion_s: float, compute_s: float, grips: int, captures: int = 0) -> float:
        """Count one step's seconds; those seconds."""
        seconds = (motion_s + compute_s + grips * self._config.grip_cost_s
                   + captures * self._config.capture_cost_s)
        self.total += seconds
        return seconds
