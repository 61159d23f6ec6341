"""The canopy record against scenes whose depth images are computed here, ray by ray, from
their geometry: what an occluder hides stays unseen, what rays pass is free, where they end is
occupied."""

from __future__ import annotations

import numpy as np
import pytest

from schemas.canopy import VoxelState, decode_states
from schemas.world import Tree
from services.perception.canopy import CanopyRecords, CanopySettings

WIDTH, HEIGHT, F = 640, 480, 400.0
CAMERA = np.array([0.0, 0.0, 1.0])
# the optical frame looking along map +x: its x is map -y, its y map -z
LOOKING_X = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
CANOPY_CENTRE = (1.5, 0.0, 1.0)
SETTINGS = CanopySettings(voxel_m=0.05, margin_m=0.0, pixel_stride=4, noise_per_m2=0.0)


def tree() -> Tree:
    return Tree.model_validate({
        "id": "t", "trunk": {"position": (1.5, 0.0), "radius": 0.05, "height": 0.6},
        "canopy": {"center": CANOPY_CENTRE, "radii": (0.3, 0.3, 0.3)},
        "nominal_stop": {"x": 0.0, "y": 0.0, "yaw": 0.0}})


def ray_xy() -> np.ndarray:
    u, v = np.meshgrid(np.arange(WIDTH, dtype=float), np.arange(HEIGHT, dtype=float))
    return np.stack(((u - WIDTH / 2) / F, (v - HEIGHT / 2) / F), axis=-1)


def depth_image(plate_x: float, plate_half: float, wall_x: float) -> np.ndarray:
    """Optical z of each pixel's first hit: a square plate facing the camera at `plate_x`
    (half side `plate_half`, centred on the optical axis), else a wall at `wall_x`. Looking
    along map x, optical z is the hit's distance along x."""
    xy = ray_xy()
    at_plate = np.abs(xy * plate_x).max(axis=-1) <= plate_half
    return np.where(at_plate, plate_x, wall_x)


def camera_pose() -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = LOOKING_X, CAMERA
    return pose


def record_after(depth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    records = CanopyRecords([tree()], SETTINGS)
    assert records.integrate(depth, ray_xy(), camera_pose()) == ["t"]
    message = records.trees["t"].message()
    states, canopy = decode_states(message)
    origin = np.array([message.origin.x, message.origin.y, message.origin.z])
    centres = origin + np.argwhere(np.ones(message.shape, bool)).reshape(
        *message.shape, 3) * message.voxel_m
    return states, canopy, centres


def test_what_a_box_hides_stays_unseen_and_what_rays_pass_is_free() -> None:
    states, canopy, centres = record_after(depth_image(0.6, 0.06, 3.0))
    lateral = np.maximum(np.abs(centres[..., 1]), np.abs(centres[..., 2] - 1.0))
    # the plate's shadow widens with distance: at x it covers |y|, |z - 1| < 0.1 x
    shadowed = canopy & (lateral < 0.1 * centres[..., 0] - 0.04)
    lit = canopy & (lateral > 0.1 * centres[..., 0] + 0.04)
    assert shadowed.sum() > 50 and lit.sum() > 250
    assert np.all(states[shadowed] == VoxelState.UNSEEN)
    assert np.all(states[lit] == VoxelState.FREE)
    assert not np.any(states == VoxelState.OCCUPIED)  # nothing in the box gave a return


def test_a_surface_in_the_canopy_is_occupied_and_what_lies_behind_it_unseen() -> None:
    states, canopy, centres = record_after(depth_image(0.6, 0.0, 1.51))
    x = centres[..., 0]  # voxel centres at 1.225 + 0.05 k: the wall is in the one at 1.525
    assert np.all(states[canopy & (x < 1.5)] == VoxelState.FREE)
    surface = canopy & (np.abs(x - 1.525) < 0.01)
    assert np.mean(states[surface] == VoxelState.OCCUPIED) > 0.95
    assert np.all(states[canopy & (x > 1.55)] == VoxelState.UNSEEN)


def test_depth_noise_keeps_free_space_off_the_surface() -> None:
    noisy = CanopySettings(voxel_m=0.05, margin_m=0.0, pixel_stride=4, noise_per_m2=0.02)
    records = CanopyRecords([tree()], noisy)
    records.integrate(depth_image(0.6, 0.0, 1.5), ray_xy(), camera_pose())
    states = records.trees["t"].states()
    # 2 sigma at 1.5 m is 9 cm, and half a voxel: free stops 11.5 cm short of the surface
    index = round((1.5 - 0.115 - records.trees["t"].origin[0]) / 0.05)
    centre_row = states[:, states.shape[1] // 2, states.shape[2] // 2]
    assert centre_row[index + 1] != VoxelState.FREE
    assert centre_row[index - 1] == VoxelState.FREE


def test_an_image_that_looks_away_leaves_the_record_alone() -> None:
    records = CanopyRecords([tree()], SETTINGS)
    away = camera_pose()
    away[:3, :3] = away[:3, :3] @ np.diag([-1.0, 1.0, -1.0])  # turned half a turn about y
    assert records.integrate(depth_image(0.6, 0.0, 3.0), ray_xy(), away) == []
    assert records.trees["t"].images == 0
    assert np.all(records.trees["t"].states() == VoxelState.UNSEEN)


def test_reset_forgets_what_was_seen() -> None:
    records = CanopyRecords([tree()], SETTINGS)
    records.integrate(depth_image(0.6, 0.0, 3.0), ray_xy(), camera_pose())
    assert np.any(records.trees["t"].states() == VoxelState.FREE)
    records.reset()
    assert np.all(records.trees["t"].states() == VoxelState.UNSEEN)


@pytest.mark.parametrize("field, value", [("states", "not base64!"), ("canopy", "")])
def test_a_malformed_record_is_refused(field: str, value: str) -> None:
    from schemas.canopy import CanopyDecodeError

    message = CanopyRecords([tree()], SETTINGS).trees["t"].message()
    with pytest.raises(CanopyDecodeError):
        decode_states(message.model_copy(update={field: value}))
