"""The mission action the control service runs, and the fleet's status."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from schemas.base import Message, Strict
from schemas.failure import FailureCode
from schemas.geometry import Pose2D
from schemas.harvest import FruitOutcome, System
from schemas.world import Id

MAX_TOUR_STOPS = 1000  # a tour may come back to a tree, but not without end


class MissionGoal(Strict):
    kind: Literal["tour", "harvest"] = Field(
        default="tour", description="tour: drive to every stop and look; harvest: pick there "
                                    "with `system`")
    system: System = Field(default="irm", description="The paper's system (section 5.4), for "
                                                      "a harvest")
    tree_ids: list[Id] | None = Field(
        default=None, min_length=1, max_length=MAX_TOUR_STOPS,
        description="The trees to visit, in order; None: every tree, in world order (an empty "
                    "list is refused: a tour of no trees is a mistake, not a success)")
    sides: Literal["lane", "both"] = Field(
        default="lane", description="lane: each tree from its nominal stop; both: then each "
                                    "again from the far lane beyond the row, in reverse order")
    resume: bool = Field(default=False, description="Go on with the mission the executor's "
                         "journal holds, which a crash cut short (the other fields are then "
                         "the journal's)")


class MissionFeedback(Strict):
    stop_index: int
    stop_count: int
    tree_id: str
    phase: str
    pose: Pose2D | None = None
    distance_remaining_m: float | None = None


class StopReport(Strict):
    tree_id: str
    target: Pose2D
    reached: bool
    position_error_m: float
    yaw_error_deg: float
    sim_seconds: float
    fruits_perceived: int | None = Field(
        default=None, description="Fruits the fruit service saw there; None: it was not asked "
                                  "or did not answer")
    station: bool = Field(default=False, description="A station planned by inverse "
                                                     "reachability, not the tree's nominal stop")
    side: Literal["lane", "far"] = Field(default="lane", description="Which lane the stop (or "
                                         "the station's tree visit) is on")
    outcomes: list[FruitOutcome] = Field(default=[], description="Each fruit's harvest there")
    harvest_seconds: float = Field(default=0.0, ge=0, description="Mission time harvesting")
    compute_seconds: float = Field(default=0.0, ge=0, description="Of sim_seconds and "
                                   "harvest_seconds, the time the robot stood waiting for a "
                                   "planner: navigation's path, the stop's look (the detector), "
                                   "the harvest's planning")
    harvest_failed: bool = Field(default=False, description="Reached, but its harvest was "
                                 "never performed, or not to its end (a fault): reason and "
                                 "code say why")
    reason: str = ""
    code: FailureCode | None = Field(default=None, description="Why the stop was not reached "
                                     "or harvested, for programs, where one is known")


class MissionResult(Strict):
    kind: Literal["tour", "harvest"] = "tour"
    system: System | None = None
    stops: list[StopReport]
    sim_seconds: float
    wall_seconds: float


class ServiceState(Strict):
    name: str
    state: Literal["starting", "alive", "restarting", "stopped", "failed"]
    pid: int | None
    restarts: int
    alive: bool


class FleetRequest(Strict):
    """The body of a status or shutdown query: nothing to say, and nothing else accepted."""


class RecordingStarted(Message):
    """The recorder's file, said once it is open: a restarted recorder goes on in a new one."""

    path: str


class FleetStatus(Message):
    robot: str
    services: list[ServiceState]
    recordings: list[str] = Field(
        default_factory=list,
        description="Every file the recorder opened in this fleet run, the current one last")
