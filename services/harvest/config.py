"""The harvest service's configuration: what it knows of the orchard, the map, the systems'
threshold, the drop pose over the bin, and the fixed costs its time accounts for."""

from __future__ import annotations

from pydantic import Field

from schemas.base import Strict
from services.harvest.reach.cache import DEFAULT_MAP_PATH

# Over the bin on the Husky's rear, tcp pointing down, 0.25 m above its rim (least squares on
# the URDF's kinematics near the stow pose; the simulator judges each release: bin or ground).
DROP_JOINTS = (-0.389, 1.697, -1.933, -0.679, -2.806, 0.0)
# Where the camera looks from at a stop: pulled back 0.2 m behind link0 and 0.9-0.95 m above it,
# the view yawed -0.55, 0 and +0.55 rad, pitched up 0.3 rad, then down 0.15 and 0.6 rad. From a
# nominal stop the arm base is 0.25-0.35 m from the canopy, too near for one image: on worlds 3
# and 4 these nine saw 66 of 73 lane-side fruits, 13 of 13 high ones, 1 of 10 deep in the canopy
# and 2 of 13 behind the trunk (without the upward row: 5 of 13 high). Least squares on the
# URDF's kinematics; each pose collision-free.
LOOK_JOINTS = (
    (0.079, 1.179, -1.195, 0.473, -1.257, -0.008),
    (-0.471, 1.179, -1.195, 0.473, -1.257, -0.008),
    (-1.021, 1.179, -1.195, 0.473, -1.257, -0.008),
    (-0.978, 1.113, -0.987, 0.440, -1.835, 0.054),
    (-0.428, 1.113, -0.987, 0.440, -1.835, 0.054),
    (0.122, 1.113, -0.987, 0.440, -1.835, 0.054),
    (0.147, 0.875, -0.530, 0.554, -2.479, 0.217),
    (-0.403, 0.875, -0.530, 0.554, -2.479, 0.217),
    (-0.953, 0.875, -0.530, 0.554, -2.479, 0.217),
)
Joints = tuple[float, float, float, float, float, float]


class HarvestConfig(Strict):
    world: str = Field(description="The surveyed world (trunks, branches, obstacles): the "
                                   "arm's obstacles and the stations' grid; its fruits unused")
    map_path: str = Field(default=str(DEFAULT_MAP_PATH), description="The reachability map "
                          "(built and cached when absent; its IRM beside it)")
    percentile: float = Field(default=40.0, ge=0, le=100, description="rm and irm attempt a "
                              "fruit whose CRS reaches this percentile of the map's")
    station_margin_m: float = Field(
        default=0.15, ge=0, le=1.0,
        description="Clearance of a station's footprint: 5 cm more than navigation's margin, "
                    "so the base can turn out of it again (measured: with navigation's own "
                    "0.10 m, a station near a trunk left no path out, world 1)")
    drop_joints: Joints = DROP_JOINTS
    look_joints: tuple[Joints, ...] = Field(default=LOOK_JOINTS, min_length=1,
                                            description="The views perceived from, in order")
    station_views: int = Field(
        default=2, ge=1, description="At a station planned for known fruits, perceive from "
        "only this many of the views, those that look nearest them (the stop's views saw the "
        "tree already; each costs about a second of wall time and one capture)")
    capture_cost_s: float = Field(default=0.5, ge=0, description="Seconds one image capture "
                                  "and its detection cost a robot (added to mission time)")
    grip_cost_s: float = Field(default=0.5, ge=0, description="Seconds to close or open the "
                               "gripper (added to mission time)")
    plan_seed: int = Field(default=0, ge=0)
    arm_timeout_s: float = Field(default=60.0, gt=0, description="Wall seconds per arm motion")
    request_timeout_s: float = Field(default=15.0, gt=0)
