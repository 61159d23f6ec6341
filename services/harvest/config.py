"""The harvest service's configuration: what it knows of the orchard, the map, the systems'
threshold, the drop pose over the bin, and the fixed costs its time accounts for."""

from __future__ import annotations

from pydantic import Field

from schemas.base import Strict
from services.harvest.reach.cache import DEFAULT_MAP_PATH

# Over the bin on the Husky's rear, tcp pointing down, 0.25 m above its rim (least squares on
# the URDF's kinematics near the stow pose; the simulator judges each release: bin or ground).
DROP_JOINTS = (-0.389, 1.697, -1.933, -0.679, -2.806, 0.0)


class HarvestConfig(Strict):
    world: str = Field(description="The surveyed world (trunks, branches, obstacles): the "
                                   "arm's obstacles and the stations' grid; its fruits unused")
    map_path: str = Field(default=str(DEFAULT_MAP_PATH), description="The reachability map "
                          "(built and cached when absent; its IRM beside it)")
    percentile: float = Field(default=40.0, ge=0, le=100, description="rm and irm attempt a "
                              "fruit whose CRS reaches this percentile of the map's")
    drop_joints: tuple[float, float, float, float, float, float] = DROP_JOINTS
    capture_cost_s: float = Field(default=0.5, ge=0, description="Seconds one image capture "
                                  "and its detection cost a robot (added to mission time)")
    grip_cost_s: float = Field(default=0.5, ge=0, description="Seconds to close or open the "
                               "gripper (added to mission time)")
    plan_seed: int = Field(default=0, ge=0)
    arm_timeout_s: float = Field(default=60.0, gt=0, description="Wall seconds per arm motion")
    request_timeout_s: float = Field(default=15.0, gt=0)
