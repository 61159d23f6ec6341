"""The navigation service's configuration: one validated model, capped by the Husky's limits."""

from __future__ import annotations

from pydantic import Field

from description import (
    MAX_ANGULAR_ACCEL,
    MAX_ANGULAR_SPEED,
    MAX_LINEAR_ACCEL,
    MAX_LINEAR_SPEED,
)
from schemas.base import Strict
from schemas.footprint import FOOTPRINT_MARGIN_M
from worldmap import GRID_RESOLUTION_M


class FollowerConfig(Strict):
    """How the path follower drives: speed caps below the Husky's limits, and its gains."""

    max_linear_speed: float = Field(default=0.8, gt=0, le=MAX_LINEAR_SPEED)
    max_angular_speed: float = Field(default=1.2, gt=0, le=MAX_ANGULAR_SPEED)
    max_linear_accel: float = Field(default=1.5, gt=0, le=MAX_LINEAR_ACCEL)
    max_angular_accel: float = Field(default=3.0, gt=0, le=MAX_ANGULAR_ACCEL)
    braking_share: float = Field(
        default=0.6, gt=0, le=1,
        description="Share of the acceleration cap the braking profile plans with, so the rate "
                    "limit can always follow it and the base stops on the spot")
    approach_gain: float = Field(
        default=2.0, gt=0, description="Speed per unit left (1/s) over the last stretch")
    min_linear_speed: float = Field(default=0.03, gt=0, description="Creep speed near a stop")
    min_angular_speed: float = Field(default=0.08, gt=0, description="Creep turn rate near a yaw")
    heading_gain: float = Field(default=2.5, gt=0, description="rad/s per rad of heading error")
    lookahead_m: float = Field(default=0.4, gt=0)
    waypoint_tolerance_m: float = Field(default=0.02, gt=0)
    turn_tolerance_rad: float = Field(
        default=0.05, gt=0, description="Heading error at which a turn in place ends")
    max_heading_error_rad: float = Field(
        default=0.5, gt=0, description="Driving stops and turns in place again beyond this")
    max_corrections: int = Field(
        default=2, ge=0, description="Short drives back onto the goal after the final turn")


class NavigationConfig(Strict):
    world: str = Field(description="World file: the grid is built from its bounds, trunks and "
                                   "obstacles")
    grid_resolution_m: float = Field(default=GRID_RESOLUTION_M, gt=0, le=0.5)
    footprint_margin_m: float = Field(default=FOOTPRINT_MARGIN_M, ge=0, le=1.0,
                                      description="Safety padding around the Husky footprint")
    start_escape_m: float = Field(
        default=0.3, ge=0,
        description="Within this of the start the bare footprint suffices, so a base that "
                    "stopped inside the margin can still leave")
    max_reverse_m: float = Field(
        default=1.5, ge=0, description="Segments up to this long may be driven backwards when "
                                       "that needs the smaller turn")
    planner_time_s: float = Field(default=1.0, gt=0, description="OMPL budget per attempt")
    planner_attempts: int = Field(default=5, ge=1,
                                  description="Replans when the executed motion would collide")
    seed: int = Field(default=0, ge=0)
    follower: FollowerConfig = FollowerConfig()
    goal_timeout_s: float = Field(default=90.0, gt=0, description="Sim seconds per goal")
    base_state_timeout_s: float = Field(
        default=2.0, gt=0, description="Wall seconds without a base state before a goal aborts")
    feedback_rate_hz: float = Field(default=5.0, gt=0, le=100)
    grid_period_s: float = Field(default=5.0, gt=0, description="Wall seconds between grids")
    scan_obstacles: bool = Field(
        default=False, description="Also mark lidar returns in the grid (obstacles the world "
                                   "file does not know)")
