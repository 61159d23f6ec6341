"""The mission action the control service runs, and the fleet's status."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from schemas.base import Message, Strict
from schemas.geometry import Pose2D


class MissionGoal(Strict):
    kind: Literal["tour"] = "tour"
    tree_ids: list[str] | None = Field(default=None, description="None: every tree, in world order")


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
    camera_frame: bool = Field(default=False, description="A camera frame was taken there")
    reason: str = ""


class MissionResult(Strict):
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


class FleetStatus(Message):
    robot: str
    services: list[ServiceState]
