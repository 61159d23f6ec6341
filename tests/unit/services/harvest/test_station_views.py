"""The views a station looks from (selection.station_views): those pointing nearest the planned
fruits as last perceived in map, the camera's axes and the base's frames taken from Pinocchio."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import description
from schemas.geometry import Pose2D
from services.harvest.config import LOOK_JOINTS
from services.harvest.selection import station_views

BASE = Pose2D(x=4.0, y=-3.0, yaw=2.5)  # away from the origin and turned: map is not link0
MODEL = pin.buildModelFromUrdf(str(description.URDF_PATH))


MAP_BASE = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, BASE.yaw),
                   np.array([BASE.x, BASE.y, description.BASE_LINK_HEIGHT]))


def _camera_in_map(q) -> tuple[np.ndarray, np.ndarray]:
    """The tcp's position and approach axis (z, the camera's) at joints q, in map."""
    data = MODEL.createData()
    pin.framesForwardKinematics(MODEL, data, np.asarray(q, float))
    tcp = MAP_BASE * data.oMf[MODEL.getFrameId(description.TOOL_FRAME)]  # the root: base_link
    return tcp.translation, tcp.rotation[:, 2]


def _ahead_in_map(q, distance_m: float) -> np.ndarray:
    position, axis = _camera_in_map(q)
    return position + distance_m * axis


def _off_axis(q, point_map: np.ndarray) -> float:
    """The angle between the camera's axis at joints q and the way to `point_map`."""
    position, axis = _camera_in_map(q)
    towards = point_map - position
    return math.acos(float(np.clip(axis @ towards / np.linalg.norm(towards), -1.0, 1.0)))


@pytest.mark.parametrize("k", [0, 4, 8])
def test_the_views_nearest_the_planned_fruits_middle_come_first(k: int) -> None:
    middle = _ahead_in_map(LOOK_JOINTS[k], 0.7)
    spread = np.array([0.0, 0.0, 0.05])
    known = {"a": middle - spread, "b": middle + spread,
             "other": _ahead_in_map(LOOK_JOINTS[(k + 4) % 9], 5.0)}  # seen, but not planned here
    chosen = station_views(LOOK_JOINTS, ["a", "b", "never_seen"], known, BASE, 2)
    assert list(chosen) == sorted(LOOK_JOINTS, key=lambda q: _off_axis(q, middle))[:2]
    assert chosen[0] == LOOK_JOINTS[k]


def test_with_none_of_its_fruits_perceived_a_station_looks_from_every_view() -> None:
    known = {"other": _ahead_in_map(LOOK_JOINTS[3], 0.7)}
    assert station_views(LOOK_JOINTS, ["never_seen"], known, BASE, 2) == LOOK_JOINTS
