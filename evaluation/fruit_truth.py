"""The fruits as they really are: the simulator's `ground_truth`, and the world it was built from.

Only the judge reads either: a mission's report compares what the robot says it harvested with
where the fruits really went.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

from pydantic import TypeAdapter

from evaluation.contact_events import ContactEvent
from fabric.node import Node
from schemas.sim import FruitTruth, GroundTruth
from schemas.world import World, load_world

TRUTH_WAIT_S = 5.0


@dataclass(frozen=True)
class MissionTruth:
    """What the judge saw of a harvest: the fruits before and after it, and the robot's
    contact events (those this session heard: a resumed mission's from before are not
    counted), and the localisation error over it (evaluation/localisation_error.py)."""

    before: list[FruitTruth]
    after: list[FruitTruth]
    contacts: list[ContactEvent]
    localisation: dict | None = None


class FruitTruthWatch:
    """The first and the newest fruit truth on a session, and when the newest came."""

    def __init__(self, node: Node) -> None:
        self._first: GroundTruth | None = None
        self._message: GroundTruth | None = None
        self._at = 0.0
        self._came = threading.Condition()
        node.subscribe(node.keys.ground_truth, GroundTruth, self._on)

    def _on(self, message: GroundTruth) -> None:
        with self._came:
            self._message, self._at = message, time.monotonic()
            self._first = self._first or message
            self._came.notify_all()

    def first(self, timeout: float = TRUTH_WAIT_S) -> list[FruitTruth] | None:
        """The fruits of the first message this watch heard, or None."""
        with self._came:
            self._came.wait_for(lambda: self._first is not None, timeout)
            return self._first.fruits if self._first is not None else None

    def after(self, moment: float, timeout: float = TRUTH_WAIT_S) -> list[FruitTruth] | None:
        """The fruits of the first message that came after `moment`, or None."""
        with self._came:
            self._came.wait_for(lambda: self._at > moment, timeout)
            return self._message.fruits if self._message is not None else None


_FRUITS = TypeAdapter(list[FruitTruth])


def save_fruits(path: Path, fruits: list[FruitTruth]) -> None:
    """The fruits' truth at a mission's start, kept for the judge of a resumed mission."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(_FRUITS.dump_json(fruits))


def load_fruits(path: Path) -> list[FruitTruth]:
    return _FRUITS.validate_json(path.read_bytes())


def judge_world(world_file: Path | None, default_seed: int) -> World:
    """The whole world the simulator ran, fruits and all: the file given, or the generated one."""
    if world_file is not None:
        return load_world(world_file)
    from services.sim.worldgen import generate_world  # the generator: only for a default world

    return generate_world(default_seed)
