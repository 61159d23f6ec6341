"""The simulator's configuration: one validated model, defaults for a quick run."""

from __future__ import annotations

import math

from pydantic import Field, model_validator

from description import ARM_MAX_ACCEL
from schemas.base import Strict
from services.sim.wind import WindLevel

DEFAULT_STATE_FILE = "run/sim-state-{robot}.json"  # beside the supervisor's run/logs/


class CameraConfig(Strict):
    """The D435i colour stream at 640x480 (ROBOT.md), with a depth range for the z-buffer."""

    width: int = Field(default=640, gt=0)
    height: int = Field(default=480, gt=0)
    fx: float = Field(default=610.0, gt=0)
    fy: float = Field(default=610.0, gt=0)
    cx: float = 320.0
    cy: float = 240.0
    near_m: float = Field(default=0.05, gt=0, description="Render clipping plane")
    far_m: float = Field(default=10.0, gt=0, description="Beyond this there is no depth")
    min_depth_m: float = Field(default=0.1, ge=0, description="Closer than this reads 0")
    jpeg_quality: int = Field(default=90, ge=1, le=100)
    # The sensor as built differs from the nominal figures above (what the fleet knows): a truth
    # drawn from the simulator's seed (services/sim/lens.py), published for evaluation only.
    ideal: bool = Field(default=False,
                        description="An ideal sensor: the nominal intrinsics and mount exactly, "
                                    "no distortion, no depth noise (overrides the fields below)")
    intrinsics_error: float = Field(
        default=0.01, ge=0, le=0.05,
        description="The true fx, fy, cx, cy differ from the nominal by up to this share")
    distortion: bool = Field(default=True, description="Plumb-bob lens distortion in the images")
    depth_noise_per_m2: float = Field(
        default=0.01, ge=0,
        description="Depth noise, 1 sigma, is this times the distance squared (m): 0.01 gives "
                    "2 % at 2 m, as a D435i; 0: none")
    mount_error_m: float = Field(default=0.005, ge=0, le=0.05,
                                 description="The true optical frame is up to this far from the "
                                             "URDF's, along each axis")
    mount_error_rad: float = Field(default=0.0175, ge=0, le=0.1,
                                   description="and turned from it by up to this much")
    # What captures may cost the sim loop (a render holds it, ~0.09-0.13 s):
    # services/sim/capture.py.
    # A capture asked for sooner than both limits allow gets the last frame again if nothing it
    # shows has moved since, else a 'rate limited' error.
    frame_interval_s: float = Field(
        default=1 / 30, ge=0,
        description="Simulated seconds from one render to the next (0: no limit): 1/30, the "
                    "D435i's 30 frames a second of its time")
    max_render_share: float = Field(
        default=0.8, gt=0, le=1,
        description="The share of the wall time renders may hold the sim loop, against a flood "
                    "of captures (1: no limit): after a render of d wall seconds the next starts "
                    "d * (1 - share) / share later at the soonest; 0.8 (d / 4) is never met by "
                    "a client that looks at its frames")

    @model_validator(mode="after")
    def _range(self) -> CameraConfig:
        if not self.near_m < self.far_m:
            raise ValueError("camera near_m must be less than far_m")
        if self.far_m * 1000 > 65535:
            raise ValueError("camera far_m must fit a 16-bit depth in millimetres (<= 65.535 m)")
        return self


class LidarConfig(Strict):
    """A 270-degree 2D scanner (as a Hokuyo UST or SICK TiM would be)."""

    angle_min: float = Field(default=-math.radians(135), ge=-math.pi, le=0)
    angle_max: float = Field(default=math.radians(135), ge=0, le=math.pi)
    beams: int = Field(default=271, ge=2, le=4096, description="271: one degree apart")
    range_min: float = Field(default=0.05, ge=0)
    range_max: float = Field(default=20.0, gt=0)


class SimConfig(Strict):
    world: str = Field(description="Path of the world file (schemas.world)")
    real_time_factor: float = Field(
        default=0.0, description="Sim seconds per wall second. <= 0: unpaced, as fast as the "
                                 "loop goes while the base or the arm moves, and "
                                 "idle_real_time_factor while nothing does (for missions and "
                                 "experiments); a person watching (Foxglove, the GUI) wants 1")
    idle_real_time_factor: float = Field(
        default=1.0, gt=0, description="Unpaced, while nothing moves: the fleet's thinking then "
                                       "takes as much sim time as it would on a robot, and the "
                                       "loop does not spin")
    command_latency_s: float = Field(
        default=0.01, ge=0, description="Sim seconds from a base state to the follower's command "
                                        "that answers it (a BaseCommand with state_time): the "
                                        "loop waits for that command there, at any pace "
                                        "(services/sim/lockstep.py)")
    lockstep_timeout_s: float = Field(
        default=0.25, gt=0, description="Wall seconds the loop waits for a follower's answer "
                                        "before it steps on without (the watchdog then applies)")
    physics_step_s: float = Field(default=0.01, gt=0, le=0.1)
    state_rate_hz: float = Field(default=25.0, gt=0)
    still_state_period_s: float = Field(
        default=0.5, gt=0, description="Unpaced, while the base or the arm moves: a state "
                                       "message that says what the last one said (a still "
                                       "arm's joints, a still base's pose) goes out this often "
                                       "in sim seconds instead (services/sim/still_states.py)")
    scan_rate_hz: float = Field(default=10.0, gt=0)
    truth_rate_hz: float = Field(default=1.0, gt=0)
    tf_static_period_s: float = Field(default=1.0, gt=0)
    cmd_timeout_s: float = Field(default=0.5, gt=0, description="Sim seconds; then the base stops")
    odom_noise: float = Field(default=0.01, ge=0,
                              description="Relative wheel-speed noise (1 sigma)")
    odom_wheel_bias: tuple[float, float] = Field(
        default=(0.005, -0.005),
        description="Relative error of the (left, right) wheel's radius as odometry believes it: "
                    "a calibration's residual, which makes odom drift from map with every turn "
                    "of the wheels (the localiser's job to correct)")
    seed: int = 0
    gui: bool = False
    camera: CameraConfig = CameraConfig()
    lidar: LidarConfig = LidarConfig()
    wind: WindLevel = Field(
        default="none", description="Fruits sway on their stems in seeded gusts "
                                    "(services/sim/wind.py; the levels in docs/simulation.md); the "
                                    "motion shows only in images and on the evaluation key")
    # The jaws' closing volume (services/sim/fruits.py): along the approach axis the fingers'
    # depth, from the palm's face to the tips (description.jaws(): 0.05 m); across it this share
    # of the fruit's radius. Why 0.5: a finger is 0.02 m wide across the closing direction and
    # squeezes the fruit on its equator only while the centre is within 0.01 m of the fingers'
    # mid-plane; farther off, a finger's edge presses at a tilt asin((d - 0.01) / r) and the
    # fruit slips out once that tilt passes the friction angle, atan 0.3 = 17 degrees for waxy
    # skin on bare fingers (sin 0.29). For the largest fruit (r 0.05 m, the world generator's)
    # that allows d <= 0.01 + 0.29 r = 0.49 r: one share for every fruit, the largest's.
    jaw_centring_share: float = Field(
        default=0.5, gt=0, le=1,
        description="A grasp holds a fruit whose centre is within this share of its radius "
                    "of the approach axis (and between the palm and the fingers' tips along it)")
    push_drop_m: float = Field(
        default=0.02, gt=0,
        description="A fruit on the tree pushed this far from where it hangs by the robot "
                    "(not by the wind) breaks off and falls")
    arm_accel_limit: float = Field(default=ARM_MAX_ACCEL, gt=0,
                                   description="rad/s^2, every joint")
    reuse_still_sensing: bool = Field(
        default=True, description="While nothing has moved, answer the lidar, the contact "
                                  "query and the carried fruits' placement with what they gave "
                                  "last (false: sense every time; the test of the reuse "
                                  "compares the two)")
    request_timeout_s: float = Field(default=10.0, gt=0,
                                     description="Wall seconds a query waits for the sim loop")
    state_file: str | None = Field(
        default=DEFAULT_STATE_FILE, min_length=1,
        description="Where the simulator keeps its state for a restart after a crash "
                    "(services/sim/persist.py); '{robot}' is replaced by the robot id, a "
                    "relative path is from the working directory; deleted on a clean shutdown; "
                    "null: no state file")
    state_period_s: float = Field(default=0.5, gt=0,
                                  description="Sim seconds between writes of the state file")
