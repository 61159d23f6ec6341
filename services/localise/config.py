"""The localiser's configuration: the particle filter's model of the lidar and of odometry."""

from __future__ import annotations

from pydantic import Field

from schemas.base import Strict


class MotionNoise(Strict):
    """How far odometry may be wrong, as standard deviations per unit of the motion it reports
    (AMCL's alphas): wheel slip and the wheels' calibration make odom drift from map."""

    per_metre_m: float = Field(default=0.05, ge=0, description="m of travel error per m")
    per_radian_rad: float = Field(default=0.05, ge=0, description="rad of turn error per rad")
    per_metre_rad: float = Field(default=0.02, ge=0, description="rad of turn error per m")


class LiDARModel(Strict):
    """The likelihood field: each return is likely by its distance to the nearest surveyed solid,
    mixed with a floor for what the survey does not hold (leaves, fruit, people)."""

    hit_sigma_m: float = Field(default=0.05, gt=0)
    random_share: float = Field(
        default=0.3, ge=0, lt=1, description="Share of returns taken as unmapped clutter")
    max_distance_m: float = Field(
        default=0.5, gt=0, description="The distance field's cap: farther is equally unlikely")
    field_resolution_m: float = Field(default=0.01, gt=0, le=0.2)
    max_beams: int = Field(default=90, ge=3, description="Returns used per scan, evenly spread")
    inlier_m: float = Field(
        default=0.15, gt=0, description="Registration: returns farther from any solid are "
                                        "clutter")


class LocaliseConfig(Strict):
    world: str = Field(description="World file: its robot start is the initial estimate; its "
                                   "trunks and obstacles, the map scans are matched against")
    initial_error_m: float = Field(
        default=0.3, ge=0, description="How far from the world's robot start the initial "
                                       "estimate is put (in a seeded direction), and the spread "
                                       "of the first particles")
    initial_error_rad: float = Field(default=0.1, ge=0)
    seed: int = Field(default=0, ge=0)
    particles: int = Field(default=500, ge=10, le=20000)
    resample_share: float = Field(
        default=0.5, gt=0, le=1,
        description="Resample when the effective particle count falls below this share")
    jitter_m: float = Field(
        default=0.005, ge=0, description="Spread added at each resampling, so a base standing "
                                         "still keeps a cloud that can still move")
    jitter_rad: float = Field(default=0.003, ge=0)
    register_below_m: float = Field(
        default=0.1, ge=0, description="Refine the cloud's mean by scan-to-map registration "
                                       "once its spread (1 sigma) is below this; 0: never")
    settled_m: float = Field(
        default=0.03, ge=0, description="While the base stands still, scans update the filter "
                                        "only until its spread (1 sigma) is below this")
    motion: MotionNoise = MotionNoise()
    lidar: LiDARModel = LiDARModel()
    odometry_history: int = Field(
        default=400, ge=2, description="Odometry messages kept to place a scan in time")
