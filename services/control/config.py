from __future__ import annotations

from pydantic import Field

from schemas.base import Strict


class ControlConfig(Strict):
    world: str = Field(description="World file: the tour visits its trees' nominal stops")
    stop_position_tolerance_m: float = Field(default=0.05, gt=0, allow_inf_nan=False)
    stop_yaw_tolerance_deg: float = Field(default=2.0, gt=0, allow_inf_nan=False)
    accept_position_error_m: float = Field(
        default=0.10, gt=0, allow_inf_nan=False,
        description="A stop counts as reached within this of its target")
    accept_yaw_error_deg: float = Field(default=5.0, gt=0, allow_inf_nan=False)
    navigate_timeout_s: float = Field(default=120.0, gt=0, allow_inf_nan=False,
                                       description="Wall seconds per stop")
    navigate_retries: int = Field(
        default=3, ge=0, le=10,
        description="Times a stop's goal is sent again after navigation or the simulator "
                    "restarted under it")
    harvest_retries: int = Field(
        default=2, ge=0, le=10,
        description="Times a stop's harvest is sent again after the harvest service, "
                    "perception or the simulator restarted under it (the restarted harvest "
                    "perceives afresh: what is in the bin is not seen again)")
    service_return_timeout_s: float = Field(
        default=10.0, gt=0, allow_inf_nan=False,
        description="Wall seconds to wait for a restarting service before giving up a stop")
    harvest_timeout_s: float = Field(default=900.0, gt=0, allow_inf_nan=False,
                                     description="Wall seconds one stop's harvest may take")
    journal_path: str | None = Field(
        default=None, description="Where the mission's journal is kept (services/control/"
                                  "journal.py): `orchard up` puts it in its run directory; "
                                  "null: none, and no mission can be resumed")
    look_at_stops: bool = Field(
        default=True, description="Ask the fruit service at each reached stop, so the report "
        "says how many fruits it saw and the recording shows them")
