from __future__ import annotations

from pydantic import Field

from schemas.base import Strict


class ControlConfig(Strict):
    world: str = Field(description="World file: the tour visits its trees' nominal stops")
    stop_position_tolerance_m: float = Field(default=0.05, gt=0)
    stop_yaw_tolerance_deg: float = Field(default=2.0, gt=0)
    accept_position_error_m: float = Field(
        default=0.10, gt=0, description="A stop counts as reached within this of its target")
    accept_yaw_error_deg: float = Field(default=5.0, gt=0)
    navigate_timeout_s: float = Field(default=120.0, gt=0, description="Wall seconds per stop")
    look_at_stops: bool = Field(
        default=True, description="Take a camera frame at each reached stop, so the recording "
        "shows what the robot saw at every tree")
