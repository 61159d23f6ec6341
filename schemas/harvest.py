"""The harvest service's contract: the harvest action (pick what was perceived here) and the
base-station planner queryables (stations for grasps, view stations for what is unseen).

A fruit is named by the id perception gave it; its position is perception's estimate. Whether a
pick really harvested a fruit is the simulator's to judge (its evaluation channel): an outcome
here is what the robot believes (the gripper held something and let go over the bin).
"""

from __future__ import annotations

from enum import StrEnum
from typing import Literal

from pydantic import Field

from schemas.base import Message, Strict
from schemas.failure import FailureCode
from schemas.geometry import Pose2D, Vector3
from schemas.world import Id

System = Literal["basic", "rm", "irm"]
Phase = Literal["perceive", "plan", "servo", "approach", "grasp", "retreat", "drop", "done"]
MAX_FRUITS_PER_GOAL = 200


class HarvestGoal(Strict):
    system: System = Field(description="basic: every fruit in the reach sphere; rm and irm: "
                                       "only fruits whose composite score clears the threshold")
    tree_id: Id = Field(description="The tree harvested: its canopy record says which views "
                                    "are worth taking")
    fruit_ids: list[Id] | None = Field(
        default=None, max_length=MAX_FRUITS_PER_GOAL,
        description="Only these perceived fruits (a station planned for them); None: all")
    new_tree: bool = Field(default=False, description="The first goal at this tree, or from "
                           "its other lane: perception forgets the fruits it fused (the last "
                           "tree's), the harvest those it tried")
    retry: bool = Field(default=False, description="Sent again after a service restarted under "
                        "the last: perception forgets what it fused (what went to the bin is "
                        "no longer there to be seen; a restarted one's fruits have new ids), "
                        "the harvest what it tried")
    views: list[int] | None = Field(
        default=None, max_length=64, description="Look from only these of the service's views "
        "(indices, in this order: a view station's); None: as the service chooses")
    base_after_sim_s: float | None = Field(
        default=None, ge=0, description="Begin from a base state at least this new (when "
        "navigation found the stop reached): one that comes late from the last metres or the "
        "last turn is not the stop's pose")


class HarvestFeedback(Strict):
    phase: Phase
    recognised: int = Field(ge=0)
    harvested: int = Field(ge=0)
    remaining: int = Field(ge=0)
    current_fruit: str | None = None


class SkipReason(StrEnum):
    """Why the harvest chose not to attempt a fruit, for programs (a choice, not a failure:
    control plans irm's stations for the first and the last)."""

    BELOW_THRESHOLD = "below_threshold"  # its CRS is below the system's threshold
    OUTSIDE_WORKSPACE = "outside_workspace"  # beyond the arm's workspace boundary (basic)
    NO_GRASP = "no_grasp"  # the map passed it, the pick's model (with the trees) has no grasp
    FALLEN = "fallen"  # it lies on the ground: a drop, not the crop (and the jaws would dig)
    ATTEMPTED_ALREADY = "attempted_already"  # tried at this tree before
    CANCELED = "canceled"  # the harvest was canceled before its turn


class FruitOutcome(Strict):
    fruit_id: str
    outcome: Literal["harvested", "failed", "skipped"]
    reason: str = ""
    position_map: Vector3
    crs: float | None = Field(default=None, description="Composite reachability score there")
    hi: float | None = Field(default=None, description="Harvestability index there")
    ri: float | None = Field(default=None, description="Reachability index there")
    mi: float | None = Field(default=None, description="Manipulability isotropy there")
    sim_seconds: float = Field(default=0.0, ge=0, description="Spent on this fruit")
    code: FailureCode | None = Field(default=None, description="Why an attempt failed, for "
                                     "programs, where one is known")
    skip: SkipReason | None = Field(default=None, description="Why it was not attempted (a "
                                    "skipped fruit's, always)")
    correction_m: float | None = Field(default=None, ge=0, description="How far the close "
                                       "look on the final approach moved the fruit's estimate "
                                       "(none: no servoing)")


class HarvestResult(Strict):
    outcomes: list[FruitOutcome]
    sim_seconds: float = Field(ge=0)
    compute_seconds: float = Field(default=0.0, ge=0, description="Of sim_seconds, the wall "
                                   "time the harvest spent planning (picks, next-best views) "
                                   "while the arm stood waiting")


class PlanFruit(Strict):
    id: Id
    position_map: Vector3


class StationRequest(Strict):
    """Plan base stations from which the arm can harvest these fruits."""

    fruits: list[PlanFruit] = Field(min_length=1, max_length=MAX_FRUITS_PER_GOAL)
    facing_yaw: float | None = Field(
        default=None, allow_inf_nan=False,
        description="Only stations on the side of the row a base with this yaw faces it from "
                    "(the lane the robot is in); None: either side")


class Station(Strict):
    pose: Pose2D = Field(description="base_link in map")
    fruit_ids: list[str]


class StationPlan(Message):
    stations: list[Station]
    unreachable: list[str] = Field(description="Fruits no free station reaches")


class ViewStationRequest(Strict):
    tree_id: Id = Field(description="The tree whose unseen canopy the views are for")
    exclude_lane_of: float | None = Field(
        default=None, description="A yaw: leave out stations facing the row as a base so "
                                  "turned does (the lane the robot has looked from already)")


class ViewStation(Strict):
    pose: Pose2D = Field(description="base_link in map")
    views: list[int] = Field(description="The service's views to look from there, best first")
    gain_voxels: float = Field(ge=0, description="Unseen canopy voxels they are expected to "
                                                 "reveal")


class ViewStationPlan(Message):
    stations: list[ViewStation]
    unseen_voxels: int = Field(ge=0, description="The tree's canopy voxels no image has seen")
