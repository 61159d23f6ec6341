"""Every key expression of the fabric, in one place.

Keys read `orchard/<robot>/<service>/<subject>`: namespaced by robot so several robots can share a
fabric, and by the publishing service so anyone can tell who owns a key.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

PREFIX = "orchard"
ALL = f"{PREFIX}/**"
# `orchard replay` republishes a recording's `orchard/...` keys under this prefix: no service of a
# fleet subscribes to it, so a replay is seen (Foxglove, a listener) but never actuates a robot.
REPLAY_PREFIX = "replay"
REPLAY_ALL = f"{REPLAY_PREFIX}/**"
_NAME = re.compile(r"^[A-Za-z0-9_\-]+$")


def check_name(kind: str, name: str) -> str:
    if not _NAME.match(name):
        raise ValueError(f"{kind} {name!r} must be letters, digits, '_' or '-'")
    return name


@dataclass(frozen=True)
class ActionKeys:
    """The keys of one action, after the zenoh-bridge-ros2dds layout."""

    base: str

    @property
    def send_goal(self) -> str:
        return f"{self.base}/_action/send_goal"

    @property
    def cancel_goal(self) -> str:
        return f"{self.base}/_action/cancel_goal"

    @property
    def get_result(self) -> str:
        return f"{self.base}/_action/get_result"

    @property
    def feedback(self) -> str:
        return f"{self.base}/_action/feedback"

    @property
    def result(self) -> str:
        return f"{self.base}/_action/result"

    @property
    def status(self) -> str:
        return f"{self.base}/_action/status"

    @property
    def queryables(self) -> tuple[str, str, str]:
        return (self.send_goal, self.cancel_goal, self.get_result)


@dataclass(frozen=True)
class Keys:
    robot: str

    def __post_init__(self) -> None:
        check_name("robot id", self.robot)

    def of(self, service: str, *subject: str) -> str:
        return "/".join((PREFIX, self.robot, service, *subject))

    def alive(self, service: str) -> str:
        return self.of(service, "alive")

    @property
    def alive_any(self) -> str:
        return self.of("*", "alive")

    # sim
    @property
    def clock(self) -> str:
        return self.of("sim", "clock")

    @property
    def base_state(self) -> str:
        """The localiser's estimate of the base's pose (BaseState, with a covariance): what
        every planner reads."""
        return self.of("localise", "base_state")

    @property
    def localise_tf(self) -> str:
        """The localiser's `map -> odom` (FrameTransforms)."""
        return self.of("localise", "tf")

    @property
    def odom(self) -> str:
        return self.of("sim", "odom")

    @property
    def joint_states(self) -> str:
        return self.of("sim", "joint_states")

    @property
    def scan(self) -> str:
        return self.of("sim", "scan")

    @property
    def tf(self) -> str:
        return self.of("sim", "tf")

    @property
    def tf_static(self) -> str:
        return self.of("sim", "tf_static")

    @property
    def contacts(self) -> str:
        return self.of("sim", "contacts")

    @property
    def camera_capture(self) -> str:
        """Queryable: a CameraRequest in, a CameraFrame out."""
        return self.of("sim", "camera", "capture")

    @property
    def camera_image(self) -> str:
        """Every capture's colour image again, as foxglove.CompressedImage."""
        return self.of("sim", "camera", "color")

    @property
    def camera_depth(self) -> str:
        return self.of("sim", "camera", "depth")

    @property
    def gripper(self) -> str:
        """Queryable: a GripperRequest in, a GripperResponse out."""
        return self.of("sim", "gripper")

    @property
    def arm(self) -> ActionKeys:
        return ActionKeys(self.of("sim", "arm"))

    @property
    def ground_truth(self) -> str:
        """Evaluation only: no planning service may read it."""
        return self.of("sim", "evaluation", "ground_truth")

    @property
    def base_truth(self) -> str:
        """Evaluation only: the base's true pose (BaseState), for the judge's localisation
        error."""
        return self.of("sim", "evaluation", "base_state")

    @property
    def contacts_truth(self) -> str:
        """Evaluation only: every contact of the robot (Contacts), sensed or not."""
        return self.of("sim", "evaluation", "contacts")

    @property
    def camera_truth(self) -> str:
        """Evaluation only: the true camera (CameraTruth) of every capture reply."""
        return self.of("sim", "evaluation", "camera_truth")

    @property
    def calibration_board(self) -> str:
        """Queryable, for calibration tests: a CalibrationBoardRequest in, a
        CalibrationBoardResponse out."""
        return self.of("sim", "calibration", "board")

    # navigation
    @property
    def cmd_vel(self) -> str:
        return self.of("navigation", "cmd_vel")

    @property
    def navigate(self) -> ActionKeys:
        return ActionKeys(self.of("navigation", "navigate"))

    @property
    def path(self) -> str:
        return self.of("navigation", "path")

    @property
    def grid(self) -> str:
        return self.of("navigation", "grid")

    @property
    def grid_view(self) -> str:
        """foxglove.Grid: the occupancy grid, for Foxglove's 3D panel."""
        return self.of("navigation", "grid_view")

    @property
    def world_scene(self) -> str:
        """foxglove.SceneUpdate: the surveyed orchard (trunks, branches, canopies, obstacles)."""
        return self.of("navigation", "world_scene")

    # perception
    @property
    def fruits(self) -> str:
        """Queryable, the fruit service: a FruitQuery in, a FruitList out."""
        return self.of("perception", "fruits")

    @property
    def locate(self) -> str:
        """Queryable: a LocateQuery in, a LocateReply out (the fruits of one new image, not
        fused: the pick's look from close by)."""
        return self.of("perception", "locate")

    @property
    def fruit_reports(self) -> str:
        """Every fruit service reply again (FruitList), so a recording keeps the queries."""
        return self.of("perception", "fruit_reports")

    @property
    def detections(self) -> str:
        """foxglove.ImageAnnotations over the camera image each fruit query used."""
        return self.of("perception", "detections")

    @property
    def fruit_markers(self) -> str:
        """foxglove.SceneUpdate: the fruits perception believes in, in `map`."""
        return self.of("perception", "fruit_markers")

    @property
    def canopy(self) -> str:
        """Queryable: a CanopyQuery in, a CanopyReport out (what the depth images have seen of
        each tree's canopy)."""
        return self.of("perception", "canopy")

    @property
    def canopy_markers(self) -> str:
        """foxglove.SceneUpdate: the canopy voxels no depth ray has reached yet, in `map`."""
        return self.of("perception", "canopy_markers")

    # harvest
    @property
    def harvest(self) -> ActionKeys:
        """Harvest the perceived fruits from where the base stands (HarvestGoal)."""
        return ActionKeys(self.of("harvest", "harvest"))

    @property
    def stations(self) -> str:
        """Queryable: a StationRequest in, a StationPlan out (inverse reachability)."""
        return self.of("harvest", "stations")

    @property
    def view_stations(self) -> str:
        """Queryable: a ViewStationRequest in, a ViewStationPlan out (views for the unseen)."""
        return self.of("harvest", "view_stations")

    @property
    def harvest_markers(self) -> str:
        """foxglove.SceneUpdate in `map`: each arm motion's planned tcp path as it starts, and
        each attempted fruit's outcome."""
        return self.of("harvest", "markers")

    # control
    @property
    def mission(self) -> ActionKeys:
        return ActionKeys(self.of("control", "mission"))

    # recorder
    @property
    def recording(self) -> str:
        """RecordingStarted: the file the recorder writes to."""
        return self.of("recorder", "recording")

    # supervisor
    @property
    def fleet_status(self) -> str:
        """Queryable: the supervisor's FleetStatus."""
        return self.of("supervisor", "status")

    @property
    def fleet_shutdown(self) -> str:
        """Queryable: asks the supervisor to stop the fleet."""
        return self.of("supervisor", "shutdown")


def replayed(key: str) -> str:
    """Where `orchard replay` republishes a recorded `key` by default."""
    return f"{REPLAY_PREFIX}/{key}"


def split(key: str) -> tuple[str, str, str] | None:
    """(robot, service, subject) of a fabric key, or None for a key outside the fabric."""
    parts = key.split("/", 3)
    if len(parts) < 4 or parts[0] != PREFIX:
        return None
    return parts[1], parts[2], parts[3]
