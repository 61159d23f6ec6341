"""View stations with the real simulator: the depth images of a tree's nominal stop go into the
canopy record, the planner places a view station for what they left unseen, and there the
simulator's own kinematics put the camera where the planner scored it, and its images reveal
about what the planner expected."""

from __future__ import annotations

import numpy as np
import pytest

import description
from schemas.geometry import Pose2D
from services.harvest.config import LOOK_JOINTS
from services.harvest.views.gain import Lens, Record
from services.harvest.views.stations import (
    ViewPlanning,
    cameras_at,
    candidate_poses,
    plan_view_stations,
    view_cameras_in_base,
)
from services.perception.canopy import CanopyRecords, CanopySettings
from services.sim.config import CameraConfig
from services.sim.frames import Transform
from services.sim.worldgen import generate_world

pytestmark = pytest.mark.integration
CAMERA = CameraConfig(ideal=True)


def _rays() -> np.ndarray:
    u, v = np.meshgrid(np.arange(CAMERA.width, dtype=float),
                       np.arange(CAMERA.height, dtype=float))
    return np.stack(((u - CAMERA.cx) / CAMERA.fx, (v - CAMERA.cy) / CAMERA.fy), axis=-1)


def _look(sim, records: CanopyRecords, base: Pose2D, views) -> list[np.ndarray]:
    """Capture from each view at `base` into the record; each capture's camera in map."""
    sim.robot.set_base(base)
    poses = []
    for joints in views:
        sim.robot.set_arm(joints)
        capture, pose = sim.capture()
        camera = np.eye(4)
        camera[:3, :3], camera[:3, 3] = pose.matrix, pose.translation
        records.integrate(capture.depth_m, _rays(), camera)
        poses.append(camera)
    return poses


def _unseen(records: CanopyRecords, tree_id: str) -> int:
    return len(Record.of(records.trees[tree_id].message()).targets)


def test_a_view_station_reveals_what_the_nominal_stop_left_unseen(make_sim) -> None:
    world = generate_world(11)
    tree = world.trees[0]
    sim = make_sim(world.model_copy(update={"trees": [tree], "fruits": [], "obstacles": []}),
                   camera=CAMERA)
    records = CanopyRecords([tree], CanopySettings())
    before = _unseen(records, tree.id)
    _look(sim, records, tree.nominal_stop, LOOK_JOINTS)
    after_stop = _unseen(records, tree.id)
    assert after_stop < before

    cameras = view_cameras_in_base(LOOK_JOINTS)
    record = Record.of(records.trees[tree.id].message())
    planned = plan_view_stations(record, candidate_poses(tree, (-0.6, -0.3, 0.0, 0.3, 0.6)),
                                 cameras, Lens(), ViewPlanning(max_stations=1))
    assert len(planned) == 1
    station = planned[0]
    assert station.pose != tree.nominal_stop and station.gain > 60

    views = [LOOK_JOINTS[i] for i in station.views]
    reached = _look(sim, records, station.pose, views)
    expected = cameras_at(station.pose, cameras[station.views])
    for got, want in zip(reached, expected, strict=True):  # PyBullet's kinematics, Pinocchio's
        np.testing.assert_allclose(got[:3, 3], want[:3, 3], atol=2e-3)
        np.testing.assert_allclose(got[:3, :3], want[:3, :3], atol=2e-3)
    revealed = after_stop - _unseen(records, tree.id)
    assert revealed >= 0.5 * station.gain, (revealed, station.gain)


def test_the_simulators_camera_is_the_planners_at_every_look_pose(make_sim) -> None:
    world = generate_world(11)
    sim = make_sim(world, camera=CAMERA)
    base = Pose2D(x=1.0, y=-1.2, yaw=0.7)
    sim.robot.set_base(base)
    planned = cameras_at(base, view_cameras_in_base(LOOK_JOINTS))
    for joints, want in zip(LOOK_JOINTS, planned, strict=True):
        sim.robot.set_arm(joints)
        got = Transform.from_pose(*sim.robot.link_pose(description.CAMERA_OPTICAL_FRAME))
        np.testing.assert_allclose(got.translation, want[:3, 3], atol=2e-3)
        np.testing.assert_allclose(got.matrix, want[:3, :3], atol=2e-3)
