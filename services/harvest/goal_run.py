"""One harvest goal as it runs: its outcomes so far, and the feedback they make."""

from __future__ import annotations

from fabric.action import ServerGoal
from schemas.geometry import Vector3
from schemas.harvest import FruitOutcome, HarvestFeedback, HarvestGoal


class GoalRun:
    def __init__(self, goal: ServerGoal[HarvestGoal, HarvestFeedback],
                 positions: dict[str, Vector3], candidates: int) -> None:
        self.goal, self.positions, self.candidates = goal, positions, candidates
        self.outcomes: list[FruitOutcome] = []
        self.harvested = 0

    def feedback(self, phase: str, fruit: str | None) -> None:
        self.goal.publish_feedback(HarvestFeedback(
            phase=phase, recognised=len(self.positions), harvested=self.harvested,
            remaining=self.candidates - len(self.outcomes), current_fruit=fruit))
