"""View gain against records built by hand: a wall of seen leaves on one side of the canopy hides
what is behind it from that side only; the views chosen are those that see behind it."""

from __future__ import annotations

import math

import numpy as np
import pytest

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
