"""The navigation action and what navigation publishes."""

from __future__ import annotations

import math

from pydantic import Field

from schemas.base import Message, Strict, Time
from schemas.geometry import Pose, Pose2D, Twist2D


class NavigateGoal(Strict):
    target: Pose2D
    # allow_inf_nan=False: a NaN is "not a finite number", not "not less than or equal to 1"
    position_tolerance_m: float = Field(default=0.05, gt=0, le=1.0, allow_inf_nan=False)
    yaw_tolerance_rad: float = Field(default=math.radians(2.0), gt=0, le=math.pi,
                                     allow_inf_nan=False)


class NavigateFeedback(Strict):
    pose: Pose2D
    velocity: Twist2D
    distance_remaining_m: float
    phase: str


class NavigateResult(Strict):
    reached: bool
    final_pose: Pose2D
    position_error_m: float
    yaw_error_deg: float
    path_length_m: float
    sim_seconds: float
    compute_seconds: float = Field(default=0.0, ge=0, description="Of sim_seconds, the simulated "
                                   "time that passed while the path was planned (the base "
                                   "standing, waiting for it), from the base states' stamps")
    sim_time: float | None = Field(default=None, ge=0,
                                   description="The simulated time of the base state final_pose "
                                               "is from")


class Path(Message):
    frame_id: str = "map"
    poses: list[Pose2D]


class OccupancyGrid(Message):
    """Row-major uint8 cells (0 free, 100 occupied), base64; origin is the (0, 0) cell's corner."""

    frame_id: str = "map"
    resolution: float = Field(gt=0)
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    origin_x: float
    origin_y: float
    data: str = Field(json_schema_extra={"contentEncoding": "base64"})


class Vector2(Strict):
    x: float = Field(gt=0)
    y: float = Field(gt=0)


class PackedElementField(Strict):
    name: str
    offset: int = Field(ge=0)
    type: int = Field(ge=0, le=8, description="1: UINT8")


class GridView(Message):
    """foxglove.Grid, field for field: the occupancy grid for Foxglove's 3D panel (one uint8
    field `occupancy`, 0 free, 100 occupied), plus our header."""

    timestamp: Time
    frame_id: str = "map"
    pose: Pose = Field(description="The (0, 0) cell's corner in frame_id")
    column_count: int = Field(gt=0)
    cell_size: Vector2
    row_stride: int = Field(gt=0)
    cell_stride: int = Field(gt=0)
    fields: list[PackedElementField]
    data: str = Field(json_schema_extra={"contentEncoding": "base64"})


# How an aborted navigate goal begins its reason when the simulator restarted under it (its code:
# sim_restarted): the plan was for the old simulator's robot, so the mission executor sends the
# goal again.
SIM_RESTARTED = "the simulator restarted"
