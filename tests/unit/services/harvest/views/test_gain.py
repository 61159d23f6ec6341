"""View gain against records built by hand: a wall of seen leaves on one side of the canopy hides
what is behind it from that side only; the views chosen are those that see behind it."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from schemas.canopy import VoxelState
from schemas.world import Tree
from services.harvest.views.gain import Lens, Record, choose_views, visibility
from services.perception.canopy import CanopyRecords, CanopySettings

CENTRE = np.array([0.0, 0.0, 1.0])


def tree() -> Tree:
    return Tree.model_validate({
        "id": "t", "trunk": {"position": (0.0, 0.0), "radius": 0.05, "height": 0.6},
        "canopy": {"center": tuple(CENTRE), "radii": (0.3, 0.3, 0.3)},
        "nominal_stop": {"x": 0.0, "y": -1.0, "yaw": math.pi / 2}})


def record(occupied_below_y: float | None = None, free_below_y: float | None = None) -> Record:
    """The canopy's box: occupied (a wall of leaves) where y < `occupied_below_y`, free where
    y < `free_below_y`, the rest unseen."""
    canopy = CanopyRecords([tree()], CanopySettings(margin_m=0.0)).trees["t"]
    y = canopy.origin[1] + np.arange(canopy.shape[1]) * canopy.voxel_m
    if free_below_y is not None:
        canopy.touched[:, y < free_below_y, :] = True
        canopy.log_odds[:, y < free_below_y, :] = -1.0
    if occupied_below_y is not None:
        canopy.touched[:, y < occupied_below_y, :] = True
        canopy.log_odds[:, y < occupied_below_y, :] = 1.0
    return Record.of(canopy.message())


def camera_at(y: float) -> np.ndarray:
    """An optical frame at (0, y, 1) looking at the canopy's centre along y."""
    forward = np.array([0.0, -np.sign(y), 0.0])
    down = np.array([0.0, 0.0, -1.0])
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack((np.cross(down, forward), down, forward))
    pose[:3, 3] = (0.0, y, 1.0)
    return pose


def test_a_wall_of_seen_leaves_hides_what_is_behind_it_from_its_side_only() -> None:
    r = record(occupied_below_y=-0.2)
    front, back = (visibility(r, camera_at(y), Lens(), unseen_opacity=0.0) for y in (-1.0, 1.0))
    assert len(r.targets) > 100
    assert front.max() == 0.0  # every line of sight from the front crosses the wall
    assert back.min() > 0.99  # from behind, unseen space is clear at opacity 0
    assert back.sum() == pytest.approx(len(r.targets))


def test_unseen_space_on_the_way_attenuates_by_the_opacity() -> None:
    r = record()
    seen = visibility(r, camera_at(1.0), Lens(), unseen_opacity=0.5)
    near = r.targets[:, 1] > 0.25  # the nearest slice: nothing unseen before it
    far = r.targets[:, 1] < -0.25
    assert seen[near].min() > 0.99
    assert seen[far].max() < 0.5 ** 8  # ten voxels of unseen canopy lie between


def test_what_is_out_of_frame_or_range_is_not_seen() -> None:
    r = record()
    away = camera_at(1.0) @ np.diag([-1.0, 1.0, -1.0, 1.0])  # turned to look away
    assert visibility(r, away, Lens(), 0.0).max() == 0.0
    assert visibility(r, camera_at(1.0), Lens(max_range_m=0.5), 0.0).max() == 0.0


def test_the_views_chosen_are_those_that_see_behind_the_wall() -> None:
    r = record(occupied_below_y=-0.2)
    poses = [camera_at(-1.0), camera_at(-0.8), camera_at(1.0), camera_at(0.9)]
    seen = np.array([visibility(r, p, Lens(), 0.5) for p in poses])
    views, gains = choose_views(seen, None, min_gain=1.0, limit=4)
    assert views[0] in (2, 3)  # from behind the wall
    assert 0 not in views and 1 not in views  # the wall's side adds nothing
    assert gains == sorted(gains, reverse=True) and gains[-1] >= 1.0


def test_a_view_that_sees_only_what_is_seen_already_adds_nothing() -> None:
    seen = np.array([[1.0, 1.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.5, 0.0]])
    views, gains = choose_views(seen, None, min_gain=0.1, limit=3)
    assert views == [0, 2] and gains == pytest.approx([2.0, 0.5])
    views, _ = choose_views(seen, np.array([1.0, 1.0, 0.0, 0.0]), min_gain=0.1, limit=3)
    assert views == [2]


def row(states: list[VoxelState]) -> Record:
    """Voxels of 10 cm in a row along x from the origin, the unseen ones the targets."""
    grid = np.array(states, np.uint8).reshape(-1, 1, 1)
    unseen = [i for i, s in enumerate(states) if s == VoxelState.UNSEEN]
    targets = np.array([[0.1 * i, 0.0, 0.0] for i in unseen])
    return Record(np.zeros(3), 0.1, grid, targets)


def camera_on_x(x: float) -> np.ndarray:
    """An optical frame at (x, 0, 0) looking along the map's +x (the row)."""
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack(([0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]))
    pose[:3, 3] = (x, 0.0, 0.0)
    return pose


U, F, LEAF = VoxelState.UNSEEN, VoxelState.FREE, VoxelState.OCCUPIED


def test_a_camera_between_voxels_sees_through_each_unseen_voxel_before_a_target_once() -> None:
    # 2.3 voxels before the row: the samples fall 3 cm short of each voxel's centre, one in
    # each of voxels 0 .. i-1 before voxel i; at opacity 0.5 voxel i is seen with 0.5 ** i
    seen = visibility(row([U] * 10), camera_on_x(-0.23), Lens(), unseen_opacity=0.5)
    np.testing.assert_allclose(seen, [1, 0.5, 0.25, 0.125, 0.0625, 0.5 ** 5, 0.5 ** 6,
                                      0.5 ** 7, 0.5 ** 8, 0.5 ** 9])


def test_a_leaf_between_voxel_centres_hides_all_that_lies_behind_it() -> None:
    # voxel 4 (0.35-0.45 m) seen occupied: the samples at 0.37 m fall in it
    seen = visibility(row([U, U, U, U, LEAF, U, U, F, U, U]), camera_on_x(-0.23), Lens(), 0.5)
    np.testing.assert_allclose(seen, [1, 0.5, 0.25, 0.125, 0, 0, 0, 0])


def test_free_voxels_on_the_way_do_not_attenuate() -> None:
    # voxels 0-2 seen free: voxel 3 is seen whole, voxel 5 through voxels 3 and 4
    seen = visibility(row([F, F, F, U, U, U]), camera_on_x(-0.23), Lens(), 0.5)
    np.testing.assert_allclose(seen, [1, 0.5, 0.25])


def test_only_voxels_nearer_than_the_range_and_beyond_the_blind_range_are_seen() -> None:
    # from 0.23 m before the row, voxel i is 0.23 + 0.1 i away: within 0.5 m voxels 0-2;
    # from 0.05 m before it, voxel 0 is nearer than the 0.1 m blind range
    seen = visibility(row([U] * 6), camera_on_x(-0.23), Lens(max_range_m=0.5), 0.0)
    np.testing.assert_allclose(seen, [1, 1, 1, 0, 0, 0])
    seen = visibility(row([U] * 4), camera_on_x(-0.05), Lens(), 0.0)
    np.testing.assert_allclose(seen, [0, 1, 1, 1])


def line(axis: int) -> Record:
    """11 unseen voxels of 0.5 m on a line through the origin along `axis`, -2.5 .. 2.5 m."""
    shape = [1, 1, 1]
    shape[axis] = 11
    origin = np.zeros(3)
    origin[axis] = -2.5
    targets = np.zeros((11, 3))
    targets[:, axis] = -2.5 + 0.5 * np.arange(11)
    return Record(origin, 0.5, np.full(shape, VoxelState.UNSEEN, np.uint8), targets)


# a camera 4 px square, focal length 1 px: it frames x / z and y / z in [-2, 2) (pixel edges)
SQUARE = Lens(width=4, height=4, fx=1.0, fy=1.0, cx=2.0, cy=2.0, min_range_m=0.5,
              max_range_m=10.0)


def test_a_voxel_is_seen_where_it_projects_into_the_image_edges_included_from_the_first() -> None:
    # from 1 m before the line, map y is the image's -x and map z its -y: u = 2 - y, v = 2 - z;
    # y = 2 falls on the image's first column (u = 0, in), y = -2 past its last (u = 4, out)
    inside = [0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 0]  # y (and z) from -2.5 to 2.5 by 0.5
    np.testing.assert_array_equal(visibility(line(1), camera_on_x(-1.0), SQUARE, 0.0), inside)
    np.testing.assert_array_equal(visibility(line(2), camera_on_x(-1.0), SQUARE, 0.0), inside)


def test_a_voxel_is_framed_by_its_direction_divided_by_its_depth() -> None:
    # 2 m before the line: u = 2 - y / 2 frames y in (-4, 4]: all 11; at 1 m only y > -2
    np.testing.assert_array_equal(visibility(line(1), camera_on_x(-2.0), SQUARE, 0.0), [1] * 11)
    lens = Lens(fx=610.0, fy=610.0, max_range_m=10.0)  # the D435i: 0.52 of the depth across
    # at 2 m, |y| < 1.05 m is framed across (a product instead of a ratio: |y| < 0.26 m), and
    # |z| < 0.79 m up and down
    np.testing.assert_array_equal(visibility(line(1), camera_on_x(-2.0), lens, 0.0),
                                  [0, 0, 0, 1, 1, 1, 1, 1, 0, 0, 0])
    np.testing.assert_array_equal(visibility(line(2), camera_on_x(-2.0), lens, 0.0),
                                  [0, 0, 0, 0, 1, 1, 1, 0, 0, 0, 0])


def test_a_voxel_at_the_blind_range_or_at_the_range_is_not_seen() -> None:
    # every voxel of the line is 1 m deep; the middle one is 1 m away, the others farther
    at_blind = Lens(width=4, height=4, fx=1.0, fy=1.0, cx=2.0, cy=2.0, min_range_m=1.0)
    assert visibility(line(1), camera_on_x(-1.0), at_blind, 0.0).max() == 0.0
    at_range = Lens(width=4, height=4, fx=1.0, fy=1.0, cx=2.0, cy=2.0, min_range_m=0.5,
                    max_range_m=1.0)
    assert visibility(line(1), camera_on_x(-1.0), at_range, 0.0).max() == 0.0
    just_past = Lens(width=4, height=4, fx=1.0, fy=1.0, cx=2.0, cy=2.0, min_range_m=0.5,
                     max_range_m=1.01)
    np.testing.assert_array_equal(visibility(line(1), camera_on_x(-1.0), just_past, 0.0),
                                  [0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0])


def test_voxels_beside_or_at_the_camera_are_not_seen_and_raise_no_warning() -> None:
    # the camera at voxel 2 of a row along x, looking across it: every voxel is 0 deep
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack(([1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]))
    pose[:3, 3] = (0.2, 0.0, 0.0)  # looking along +y
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        seen = visibility(row([U] * 5), pose, Lens(), 0.0)
    np.testing.assert_array_equal(seen, [0, 0, 0, 0, 0])


def test_the_state_at_a_point_is_its_nearest_voxel_centres_and_free_outside() -> None:
    r = row([U, LEAF, F, LEAF])
    points = np.array([[0.04, 0.0, 0.0], [0.06, 0.0, 0.0], [0.26, 0.04, -0.04],
                       [-0.06, 0.0, 0.0], [0.36, 0.0, 0.0], [0.1, 0.06, 0.0]])
    states = r.state_at(points)
    np.testing.assert_array_equal(states, [U, LEAF, LEAF, F, F, F])
    assert states.dtype == r.states.dtype  # the record's own encoding


def test_no_views_choose_nothing() -> None:
    assert choose_views(np.zeros((0, 3)), None, min_gain=0.0, limit=2) == ([], [])
