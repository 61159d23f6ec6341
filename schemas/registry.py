"""Which model travels on which key: the recorder's schemas and the docs come from here."""

from __future__ import annotations

import json
from functools import cache

from pydantic import BaseModel

from schemas import action, canopy, harvest, mission, navigation, perception, sim
from schemas.keys import ActionKeys, Keys, split

_ROBOT = "_"


def _action(keys: ActionKeys, goal: type, feedback: type,
            result: type) -> dict[str, type[BaseModel]]:
    return {
        keys.send_goal: action.GoalRequest[goal],  # type: ignore[valid-type]
        keys.cancel_goal: action.CancelRequest,
        keys.get_result: action.ResultRequest,
        keys.feedback: action.ActionFeedback[feedback],  # type: ignore[valid-type]
        keys.result: action.ActionResult[result],  # type: ignore[valid-type]
        keys.status: action.ActionStatus,
    }


@cache
def _by_subject() -> dict[tuple[str, str], type[BaseModel]]:
    k = Keys(_ROBOT)
    table: dict[str, type[BaseModel]] = {
        k.clock: sim.Clock,
        k.base_state: sim.BaseState,
        k.localise_tf: sim.FrameTransforms,
        k.base_truth: sim.BaseState,
        k.odom: sim.Odometry,
        k.joint_states: sim.JointState,
        k.scan: sim.LaserScan,
        k.tf: sim.FrameTransforms,
        k.tf_static: sim.FrameTransforms,
        k.contacts: sim.Contacts,
        k.camera_capture: sim.CameraRequest,
        k.camera_image: sim.CompressedImage,
        k.camera_depth: sim.CompressedImage,
        k.gripper: sim.GripperRequest,
        k.ground_truth: sim.GroundTruth,
        k.camera_truth: sim.CameraTruth,
        k.contacts_truth: sim.Contacts,
        k.calibration_board: sim.CalibrationBoardRequest,
        k.cmd_vel: sim.BaseCommand,
        k.path: navigation.Path,
        k.grid: navigation.OccupancyGrid,
        k.grid_view: navigation.GridView,
        k.world_scene: perception.SceneUpdate,
        k.fruits: perception.FruitQuery,
        k.locate: perception.LocateQuery,
        k.fruit_reports: perception.FruitList,
        k.detections: perception.ImageAnnotations,
        k.fruit_markers: perception.SceneUpdate,
        k.canopy: canopy.CanopyQuery,
        k.canopy_markers: perception.SceneUpdate,
        k.stations: harvest.StationRequest,
        k.view_stations: harvest.ViewStationRequest,
        k.harvest_markers: perception.SceneUpdate,
        k.fleet_status: mission.FleetStatus,
        k.recording: mission.RecordingStarted,
    }
    table |= _action(k.arm, sim.ArmTrajectoryGoal, sim.ArmTrajectoryFeedback,
                     sim.ArmTrajectoryResult)
    table |= _action(k.navigate, navigation.NavigateGoal, navigation.NavigateFeedback,
                     navigation.NavigateResult)
    table |= _action(k.harvest, harvest.HarvestGoal, harvest.HarvestFeedback,
                     harvest.HarvestResult)
    table |= _action(k.mission, mission.MissionGoal, mission.MissionFeedback,
                     mission.MissionResult)
    out = {}
    for key, model in table.items():
        parts = split(key)
        assert parts is not None
        out[(parts[1], parts[2])] = model
    return out


def model_for_key(key: str) -> type[BaseModel] | None:
    """The model published on `key` for any robot, or None for a key we do not know."""
    parts = split(key)
    if parts is None:
        return None
    return _by_subject().get((parts[1], parts[2]))


FOXGLOVE_SCHEMAS = {
    sim.CompressedImage: "foxglove.CompressedImage",
    sim.FrameTransforms: "foxglove.FrameTransforms",
    perception.ImageAnnotations: "foxglove.ImageAnnotations",
    perception.SceneUpdate: "foxglove.SceneUpdate",
    navigation.GridView: "foxglove.Grid",
}


def schema_name(model: type[BaseModel]) -> str:
    return FOXGLOVE_SCHEMAS.get(model, f"orchard.{model.__name__}")


@cache
def json_schema(model: type[BaseModel]) -> str:
    return json.dumps(model.model_json_schema(), sort_keys=True)


def all_models() -> list[type[BaseModel]]:
    return sorted(set(_by_subject().values()), key=lambda m: m.__name__)
