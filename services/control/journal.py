"""The mission's journal: the goal, the parts of the tour done and their reports, written
atomically after each part, so a mission its executor did not outlive can be resumed
(`orchard run --resume`) instead of started again.

A part is a tree's stop on one side with what was done from it (its grasp stations, and in the
paper's one-lane irm its lane's view stations): `lane:tree1`, `far:tree1`; and in one-lane irm
a tree's view stations in the other lane, visited on the way back: `views:tree1`. A part is
done once it has run without the mission being canceled in it; a resumed mission does again the
part it was cut short in. The harvest goal in flight when the executor went away is in the
journal too: the resumed mission adopts it (its result, by goal id, from the harvest service)
instead of sending that harvest again, so its outcomes are in the report.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

from pydantic import Field, ValidationError

from schemas.base import Strict
from schemas.harvest import HarvestGoal
from schemas.mission import MissionGoal, StopReport


class InFlight(Strict):
    """A harvest goal sent and not ended yet, and the stop's report when it was sent."""

    goal_id: str = Field(min_length=1, max_length=64)
    goal: HarvestGoal
    report: StopReport


class Journal(Strict):
    goal: MissionGoal
    done: list[str] = Field(default=[], description="The parts of the tour done, in order")
    stops: list[StopReport] = Field(default=[], description="Every stop's report so far")
    sim_seconds: float = Field(default=0.0, ge=0)
    wall_seconds: float = Field(default=0.0, ge=0)
    finished: bool = False
    in_flight: InFlight | None = None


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
    part = path.with_name(path.name + ".part")  # pragma: no mutate
    part.write_text(journal.model_dump_json())
    os.replace(part, path)



class Ledger:
    """A mission's journal as it runs: its reports so far, the parts done and the time spent
    (a resumed mission's added to what its journal had), written after each part to `path`,
    where there is one."""

    def __init__(self, journal: Journal, path: Path | None,
                 sim_time: Callable[[], float]) -> None:
        self.journal, self._path, self._sim_time = journal, path, sim_time
        self.done = set(journal.done)
        self.reports: list[StopReport] = list(journal.stops)
        self._prior = (journal.sim_seconds, journal.wall_seconds)
        self._started = (sim_time(), time.monotonic())
        self.pending = journal.in_flight  # a resumed mission's, to adopt

    def sent(self, flight: InFlight | None) -> None:
        """A harvest goal sent (None: the one in flight ended), written at once."""
        self.journal = self.journal.model_copy(update={"in_flight": flight})
        self._write()

    def record(self, part: str | None, finished: bool = False) -> None:
        """`part` done (None: nothing new but the reports and the time), and whether the
        mission is over."""
        self.journal = self.journal.model_copy(update={
            "done": self.journal.done + ([part] if part is not None else []),
            "stops": list(self.reports), "finished": finished,
            "sim_seconds": round(self._prior[0] + self._sim_time() - self._started[0], 3),
            "wall_seconds": round(self._prior[1] + time.monotonic() - self._started[1], 3)})
        self._write()

    def _write(self) -> None:
        if self._path is not None:
            write_journal(self._path, self.journal)
