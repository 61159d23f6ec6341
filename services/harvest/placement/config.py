"""The base planner's constants, every one the paper's text lost chosen here (docs/reachability.md,
"Constants the paper's text lost", says why)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from schemas.base import Strict
from schemas.footprint import FOOTPRINT_MARGIN_M
from worldmap import GRID_RESOLUTION_M


class BasePlanConfig(Strict):
    z_tolerance_m: float | None = Field(
        default=None, gt=0, le=0.2,
        description="Arm-base height vs the mount height; None: half the map's resolution")
    tilt_tolerance_deg: float = Field(default=1.0, ge=0, le=10,
                                      description="Roll and pitch of a candidate arm base")
    yaw_limit_deg: float = Field(default=45.0, gt=0, le=90,
                                 description="Base yaw either side of facing the tree row")
    yaw_step_deg: float = Field(default=7.5, gt=0, le=45,
                                description="Yaw samples of the harvest poses about the vertical")
    approach_cone_deg: float | None = Field(
        default=None, gt=0, le=90,
        description="Approach axis vs the direction into the row; None: the map's harvest cone")
    min_front_m: float = Field(default=0.4, ge=0, description="Fruit ahead of the arm base (x)")
    crs_weight: float = Field(default=0.7, ge=0, description="Weight of the map's CRS")
    distance_weight: float = Field(default=0.3, ge=0, description="Weight of the distance score")
    footprint_margin_m: float = Field(default=FOOTPRINT_MARGIN_M, ge=0,
                                      le=1.0, description="As navigation pads the footprint")
    grid_resolution_m: float = Field(default=GRID_RESOLUTION_M, gt=0,
                                     le=0.5)
    height_bin_m: float = Field(default=0.01, gt=0, le=0.05,
                                description="Fruit heights share candidate tables per bin")
    validated_per_fruit: int = Field(default=16, ge=1,
                                     description="Best estimates re-scored by the KD-tree")
    pool_per_fruit: int = Field(default=20, ge=1,
                                description="Candidate stations each fruit gives the planners")
    max_fruits_per_station: int = Field(default=4, ge=1, le=50,
                                        description="The paper's group size limit")
    cover_capacity: int | None = Field(default=None, ge=1, le=50,
                                       description="Fruits per cover station; None: no limit")
    density_radius_m: float = Field(default=0.1, gt=0)
    density_min_positions: int = Field(default=25, ge=1)
    min_hull_area_m2: float = Field(default=0.02, ge=0)
    grasp_seeds: int = Field(default=2, ge=1, le=50, description="IK seeds per fruit and station")
    rescue_candidates: int = Field(default=16, ge=0, le=200,
                                   description="A fruit whose grasps all fail: more candidates")
    method: Literal["cover", "paper"] = "cover"
    seed: int = Field(default=0, ge=0)
