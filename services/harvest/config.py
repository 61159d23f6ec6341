"""The harvest service's configuration: what it knows of the orchard, the map, the systems'
threshold, the drop pose over the bin, and the fixed costs its time accounts for."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from description import STOW_JOINTS
from schemas.base import Strict
from schemas.footprint import FOOTPRINT_MARGIN_M
from services.harvest.pick.servo import ServoSettings
from services.harvest.placement.ik_search import IkSearch
from services.harvest.reach.cache import DEFAULT_MAP_PATH
from services.harvest.reach.criterion import MapCriterion
from services.harvest.views.config import ViewConfig

# Over the bin on the Husky's rear, tcp pointing down, 0.25 m above its rim (least squares on
# the URDF's kinematics near the stow pose; the simulator judges each release: bin or ground).
DROP_JOINTS = (-0.389, 1.697, -1.933, -0.679, -2.806, 0.0)
# Where the camera looks from at a stop: 0.2 m behind link0 and, row by row, 0.95, 0.75 and
# 0.6 m above it, pitched up 0.3 rad, down 0.1 and down 0.5 rad, each row yawed -0.55, 0 and
# +0.55 rad (left to right, then back). From a nominal stop the arm base is 0.25-0.35 m from the
# canopy, too near for one image. Of the generated fruits these nine saw, on worlds 3 and 4,
# 67 of 73 lane-side, 13 of 13 high, 0 of 10 deep in the canopy and 3 of 13 behind the trunk
# (those are seen from the far lane); on worlds 11 and 1, 63 of 70 lane-side. The unseen rest
# hide behind foliage from anywhere in the lane the arm reaches: shifting the camera 0.2-0.35 m
# sideways for parallax saw 62 and 58 of those 70. Least squares on the URDF's kinematics;
# each pose collision-free.
LOOK_JOINTS = (
    (-0.786, 1.150, -1.327, 0.254, -1.099, -0.046),
    (-0.471, 1.179, -1.195, 0.473, -1.257, -0.008),
    (-0.167, 1.199, -1.135, 0.705, -1.319, 0.043),
    (-0.110, 1.485, -1.414, 0.666, -1.727, 0.044),
    (-0.433, 1.467, -1.478, 0.432, -1.661, -0.004),
    (-0.765, 1.440, -1.623, 0.215, -1.492, -0.039),
    (-0.764, 1.588, -1.775, 0.197, -1.887, -0.042),
    (-0.428, 1.616, -1.618, 0.427, -2.068, -0.001),
    (-0.097, 1.636, -1.545, 0.680, -2.143, 0.066),
)
Joints = tuple[float, float, float, float, float, float]

# A station keeps this much more clear than navigation's margin, so the base can turn out of it
# again (measured: with navigation's own margin, a station near a trunk left no path out, world 1).
STATION_TURN_ROOM_M = 0.05


class HarvestConfig(Strict):
    world: str = Field(description="The surveyed world (trunks, branches, obstacles): the "
                                   "arm's obstacles and the stations' grid; its fruits unused")
    map_path: str = Field(default=str(DEFAULT_MAP_PATH), description="The reachability map "
                          "(built and cached when absent; its IRM beside it)")
    decision: Literal["map", "map_and_trees"] = Field(
        default="map_and_trees", description="What rm and irm attempt: map: the CRS threshold "
        "alone (the paper's; Tables 1 and 2); map_and_trees: also a collision-free grasp by "
        "the pick's IK among the surveyed trunks, branches, posts and crates")
    percentile: float = Field(default=40.0, ge=0, le=100, description="rm and irm attempt a "
                              "fruit whose CRS reaches this percentile of the map's")
    weights: tuple[float, float, float] | None = Field(
        default=None, description="HI:RI:MI of the score rm and irm rank by, from the map's "
        "stored indices (Tables 1 and 2: 0:1:0 is RI alone); None: the map's CRS as built")

    @field_validator("weights")
    @classmethod
    def _some_weight(cls, weights):
        if weights is not None and (min(weights) < 0 or sum(weights) <= 0):
            raise ValueError("weights are HI:RI:MI, none negative, not all zero")
        return weights

    @property
    def criterion(self) -> MapCriterion:
        return MapCriterion(self.weights, self.percentile)
    fallen_below_m: float = Field(
        default=0.2, ge=0, description="A fruit whose centre the camera puts lower than this "
        "above the ground has fallen: a drop is a cull, not the crop, and the jaws would strike "
        "the ground (trees bear from about 0.3 m up; a fallen apple's centre lies at 0.04 m)")
    station_margin_m: float = Field(
        # rounded: 0.1 + 0.05 is 0.15000000000000002 in binary, and the resolved configuration
        # is printed at start-up
        default=round(FOOTPRINT_MARGIN_M + STATION_TURN_ROOM_M, 6), ge=0, le=1.0,
        description="Clearance of a station's footprint: navigation's margin and room to "
                    "turn out of it again (STATION_TURN_ROOM_M)")
    drop_joints: Joints = DROP_JOINTS
    stow_joints: Joints = Field(default=STOW_JOINTS, description="Where the arm ends every "
                                "harvest: folded over the base, so the base may drive and turn "
                                "(an arm left at a failed grasp's retreat swept through the "
                                "canopy as the base turned away)")
    look_joints: tuple[Joints, ...] = Field(default=LOOK_JOINTS, min_length=1,
                                            description="The views perceived from, in order")
    station_views: int = Field(
        default=2, ge=1, description="At a station planned for known fruits, perceive from "
        "only this many of the views, those that look nearest them (the stop's views saw the "
        "tree already; each costs about a quarter second of wall time and one capture)")
    ik_search: IkSearch = Field(default_factory=IkSearch, description="Stations for what the "
                                "map has no pose for, by the pick's IK (placement/ik_search.py)")
    views: ViewConfig = Field(default_factory=ViewConfig, description="irm's views for the "
                              "canopy its stops did not see (view stations)")
    servo: ServoSettings = Field(default_factory=ServoSettings, description="The closed-loop "
                                 "final approach (pick/servo.py)")
    capture_cost_s: float = Field(default=0.5, ge=0, description="Seconds one image capture "
                                  "and its detection cost a robot (added to mission time)")
    grip_cost_s: float = Field(default=0.5, ge=0, description="Seconds to close or open the "
                               "gripper (added to mission time)")
    plan_seed: int = Field(default=0, ge=0)
    arm_timeout_s: float = Field(default=60.0, gt=0, description="Wall seconds per arm motion")
    request_timeout_s: float = Field(default=15.0, gt=0)
