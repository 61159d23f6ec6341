"""View stations against a record built by hand: a row of 10 cm voxels along the map's x, and a
base that carries two cameras looking along the row, 0.4 m apart, each reaching 0.4 m past its
blind range; so a station's gain is the count of unseen voxels its cameras reach, written out."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import description
from schemas.canopy import VoxelState
from schemas.geometry import Pose2D
from schemas.world import Tree
from services.harvest.config import LOOK_JOINTS
from services.harvest.views.gain import Lens, Record
from services.harvest.views.stations import (
    ViewPlanning,
    cameras_at,
    candidate_poses,
    next_best_views,
    plan_view_stations,
    view_cameras_in_base,
)

# from 0.13 m before a voxel, a camera sees it and the three after it: 0.13, 0.23, 0.33 and
# 0.43 m away, past the 0.1 m blind range and short of the 0.5 m range (its samples of the
# way fall 3 cm short of each voxel centre, never on a boundary)
LENS = Lens(max_range_m=0.5)


def row(unseen: range, length: int = 20) -> Record:
    """A row of `length` voxels from the origin along x, those in `unseen` unseen, the rest
    seen free (no targets, and clear on the way)."""
    states = [VoxelState.UNSEEN if i in unseen else VoxelState.FREE for i in range(length)]
    targets = np.array([[0.1 * i, 0.0, 0.0] for i in unseen])
    return Record(np.zeros(3), 0.1, np.array(states, np.uint8).reshape(-1, 1, 1), targets)


def camera_in_base(forward_m: float) -> np.ndarray:
    """An optical frame `forward_m` ahead of base_link, at the map's z = 0, looking ahead."""
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack(([0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]))
    pose[:3, 3] = (forward_m, 0.0, -description.BASE_LINK_HEIGHT)
    return pose


CAMERAS = np.array([camera_in_base(0.0), camera_in_base(0.4)])


def facing(voxel: int) -> Pose2D:
    """The base whose first camera sees voxels `voxel`..+3 and second +4..+7."""
    return Pose2D(x=0.1 * voxel - 0.13, y=0.0, yaw=0.0)


# unseen voxels 1-17: A (facing 0) reaches 1-7, B (facing 4) 4-11, C (facing 12) 12-17
A, B, C = facing(0), facing(4), facing(12)
RECORD = row(range(1, 18))


def test_a_base_carries_its_cameras_turned_with_its_heading() -> None:
    base = Pose2D(x=1.0, y=2.0, yaw=math.pi / 2)
    camera = cameras_at(base, CAMERAS)[1]
    # 0.4 m ahead of a base heading along +y; looking along +y
    np.testing.assert_allclose(camera[:3, 3], [1.0, 2.4, 0.0], atol=1e-12)
    np.testing.assert_allclose(camera[:3, 2], [0.0, 1.0, 0.0], atol=1e-12)


def test_stations_are_taken_best_first_by_what_they_add_to_those_chosen() -> None:
    # B reaches 8; then A adds only 1-3 (4-7 are B's), C adds 12-17: C, and A's 3 is too few
    planning = ViewPlanning(unseen_opacity=0.0, min_view_gain=1.0, min_station_gain=5.0,
                            views_per_station=2, max_stations=3)
    planned = plan_view_stations(RECORD, [A, B, C], CAMERAS, LENS, planning)
    assert [p.pose for p in planned] == [B, C]
    assert [p.gain for p in planned] == pytest.approx([8.0, 6.0])
    assert [p.views for p in planned] == [[0, 1], [0, 1]]  # C: 12-15, then 16-17


def test_a_lower_station_threshold_takes_what_the_others_left() -> None:
    planning = ViewPlanning(unseen_opacity=0.0, min_view_gain=1.0, min_station_gain=3.0,
                            views_per_station=2, max_stations=3)
    planned = plan_view_stations(RECORD, [A, B, C], CAMERAS, LENS, planning)
    assert [p.pose for p in planned] == [B, C, A]
    assert planned[2].gain == pytest.approx(3.0) and planned[2].views == [0]  # 1-3


def test_no_more_stations_than_the_limit() -> None:
    planning = ViewPlanning(unseen_opacity=0.0, min_view_gain=1.0, min_station_gain=1.0,
                            views_per_station=2, max_stations=1)
    assert [p.pose for p in plan_view_stations(RECORD, [A, B, C], CAMERAS, LENS, planning)] == [B]


def test_a_station_whose_gain_lies_between_the_view_and_station_thresholds_is_not_taken() -> None:
    # after B, C's first camera adds 12-15 (4: a view, at the view threshold 4) and its second
    # 16-17 (2: none); C's 4 is under the station threshold 7, so B stands alone
    planning = ViewPlanning(unseen_opacity=0.0, min_view_gain=4.0, min_station_gain=7.0,
                            views_per_station=2, max_stations=3)
    planned = plan_view_stations(RECORD, [A, B, C], CAMERAS, LENS, planning)
    assert [(p.pose, p.views, p.gain) for p in planned] == [(B, [0, 1], 8.0)]


def test_stations_whose_views_each_add_too_little_are_not_taken() -> None:
    # each camera reaches at most 4 voxels: under the view threshold 5, no station has a view,
    # whatever the station threshold
    planning = ViewPlanning(unseen_opacity=0.0, min_view_gain=5.0, min_station_gain=0.0,
                            views_per_station=2, max_stations=3)
    assert plan_view_stations(RECORD, [A, B, C], CAMERAS, LENS, planning) == []


def test_one_camera_per_station_when_the_planning_says_so() -> None:
    planning = ViewPlanning(unseen_opacity=0.0, min_view_gain=1.0, min_station_gain=1.0,
                            views_per_station=1, max_stations=1)
    planned = plan_view_stations(RECORD, [A, B, C], CAMERAS, LENS, planning)
    # A's cameras reach 3 and 4, B's 4 and 4, C's 4 and 2: the first 4 found is A's second
    assert [(p.pose, p.views, p.gain) for p in planned] == [(A, [1], 4.0)]


def test_unseen_space_on_the_way_counts_by_the_opacity() -> None:
    # at opacity 0.5, B's first camera sees voxels 4-7 with 1, 1/2, 1/4, 1/8; its second
    # camera, 0.4 m on, sees 8-11 the same: 2 * 1.875
    planning = ViewPlanning(unseen_opacity=0.5, min_view_gain=0.5, min_station_gain=1.0,
                            views_per_station=2, max_stations=1)
    planned = plan_view_stations(row(range(4, 12)), [B], CAMERAS, LENS, planning)
    assert len(planned) == 1 and planned[0].gain == pytest.approx(3.75)


def test_nothing_unseen_or_no_candidates_plans_nothing() -> None:
    planning = ViewPlanning(unseen_opacity=0.0, min_view_gain=0.0, min_station_gain=0.0)
    assert plan_view_stations(row(range(0)), [A, B], CAMERAS, LENS, planning) == []
    assert plan_view_stations(RECORD, [], CAMERAS, LENS, planning) == []


def test_the_next_best_views_are_the_candidate_look_poses_that_add_enough() -> None:
    cameras = np.array([camera_in_base(0.0), camera_in_base(0.4), camera_in_base(0.8)])
    # from A: look pose 0 reaches 1-3, 1 reaches 4-7, 2 reaches 8-11; candidates 2 and 0 only
    planning = ViewPlanning(unseen_opacity=0.0, min_view_gain=3.0)
    assert next_best_views(RECORD, A, cameras, [2, 0], LENS, planning) == [2, 0]
    strict = ViewPlanning(unseen_opacity=0.0, min_view_gain=4.0)
    assert next_best_views(RECORD, A, cameras, [0, 2, 1], LENS, strict) == [2, 1]
    assert next_best_views(RECORD, A, cameras, [], LENS, planning) == []
    assert next_best_views(row(range(0)), A, cameras, [0, 1], LENS, planning) == []


def test_the_next_best_views_count_unseen_space_by_the_opacity() -> None:
    cameras = np.array([camera_in_base(0.0), camera_in_base(0.4)])
    # from B at opacity 0.5, each camera's four voxels count 1.875: under 2, over 1.8
    assert next_best_views(RECORD, B, cameras, [0, 1], LENS,
                           ViewPlanning(unseen_opacity=0.5, min_view_gain=2.0)) == []
    assert next_best_views(RECORD, B, cameras, [1, 0], LENS,
                           ViewPlanning(unseen_opacity=0.5, min_view_gain=1.8)) == [1, 0]


def tree(yaw: float = math.pi / 2) -> Tree:
    return Tree.model_validate({
        "id": "t", "trunk": {"position": (0.0, 0.0), "radius": 0.05, "height": 0.6},
        "canopy": {"center": (0.0, 0.0, 1.0), "radii": (0.3, 0.3, 0.3)},
        "nominal_stop": {"x": 0.2, "y": -1.0, "yaw": yaw}})


def test_candidates_are_each_stop_slid_along_the_row_at_its_heading() -> None:
    # the stop heads +y at (0.2, -1): along the row is +x; the far stop at (0.2, 1) heads -y,
    # so its slide runs the other way
    poses = candidate_poses(tree(), (-0.3, 0.5))
    got = [(p.x, p.y, p.yaw) for p in poses]
    want = [(-0.1, -1.0, math.pi / 2), (0.7, -1.0, math.pi / 2),
            (0.5, 1.0, -math.pi / 2), (-0.3, 1.0, -math.pi / 2)]
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_candidates_of_a_stop_at_an_angle_slide_at_right_angles_to_its_heading() -> None:
    # heading 60 degrees, (1/2, r3/2): the slide runs (r3/2, -1/2); the far stop, at (0.2, 1)
    # heading -60 degrees, slides along (-r3/2, -1/2)
    r3 = math.sqrt(3)
    poses = candidate_poses(tree(math.pi / 3), (-0.3, 0.5))
    got = [(p.x, p.y, p.yaw) for p in poses]
    want = [(0.2 - 0.15 * r3, -0.85, math.pi / 3), (0.2 + 0.25 * r3, -1.25, math.pi / 3),
            (0.2 + 0.15 * r3, 1.15, -math.pi / 3), (0.2 - 0.25 * r3, 0.75, -math.pi / 3)]
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_the_look_poses_cameras_are_the_urdfs_optical_frames_in_base_link() -> None:
    model = pin.buildModelFromUrdf(str(description.URDF_PATH))
    data = model.createData()
    cameras = view_cameras_in_base(LOOK_JOINTS[:2])
    assert cameras.shape == (2, 4, 4)
    for joints, got in zip(LOOK_JOINTS[:2], cameras, strict=True):
        pin.framesForwardKinematics(model, data, np.array(joints))
        base = data.oMf[model.getFrameId(description.BASE_FRAME)]
        camera = data.oMf[model.getFrameId(description.CAMERA_OPTICAL_FRAME)]
        np.testing.assert_allclose(got, (base.inverse() * camera).homogeneous, atol=1e-6)
