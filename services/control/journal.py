"""The mission's journal: the goal, the parts of the tour done and their reports, written
atomically after each part, so a mission its executor did not outlive can be resumed
(`orchard run --resume`) instead of started again.

A part is a tree's stop on one side with what was done from it (its grasp stations, and in the
paper's one-lane irm its lane's view stations): `lane:tree1`, `far:tree1`; and in one-lane irm
a tree's view stations in the other lane, visited on the way back: `views:tree1`.
"""

from __future__ import annotations

import os
from pathlib import Path

from pydantic import Field, ValidationError

from schemas.base import Strict
from schemas.mission import MissionGoal, StopReport


class Journal(Strict):
    goal: MissionGoal
    done: list[str] = Field(default=[], description="The parts of the tour done, in order")
    stops: list[StopReport] = Field(default=[], description="Every stop's report so far")
    sim_seconds: float = Field(default=0.0, ge=0)
    wall_seconds: float = Field(default=0.0, ge=0)
    finished: bool = False


def read_journal(path: Path) -> Journal | None:
    """The journal at `path`; None where there is none. ValueError for one that does not read."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    try:
        return Journal.model_validate_json(text)
    except ValidationError as exc:
        raise ValueError(f"{path}: not a mission journal ({exc.error_count()} errors)") from exc


def write_journal(path: Path, journal: Journal) -> None:
    """Whole or not at all: a crash mid-write leaves the last journal."""
    path.parent.mkdir(parents=True, exist_ok=True)
    part = path.with_name(path.name + ".part")
    part.write_text(journal.model_dump_json())
    os.replace(part, path)
