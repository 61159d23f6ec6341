"""Labelled views: boxes and visibility from the segmentation mask, checked against the pinhole
projection of a fruit whose place we know; seeded looks that differ between worlds."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from evaluation.labelled_views import LabelledWorld, camera_poses, write_split
from schemas.world import Fruit, Leaf
from services.sim.config import CameraConfig
from services.sim.frames import Transform
from services.sim.worldgen import generate_world
from tests.sim_worlds import one_tree_world

pytestmark = pytest.mark.integration

IDEAL = CameraConfig(ideal=True)
FRUIT = Fruit(id="f1", tree_id="tree1", position=(2.0, -0.9, 1.3), radius=0.04)
# optical frame (z forward, y down) 0.6 m before the fruit, looking along +y
LOOK_AT_FRUIT = Transform(np.array([2.0, -1.5, 1.3]),
                          Rotation.from_matrix(np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]])))


def _scene(world, **kwargs) -> LabelledWorld:
    return LabelledWorld(world, sim_seed=0, camera=IDEAL, **kwargs)


def test_an_unoccluded_fruit_is_boxed_where_the_pinhole_puts_it() -> None:
    scene = _scene(one_tree_world(fruits=[FRUIT]))
    try:
        view = scene.view(LOOK_AT_FRUIT)
    finally:
        scene.close()
    (label,) = view.labels
    x, y, z = LOOK_AT_FRUIT.inverse().apply(np.array(FRUIT.position))
    u, v = IDEAL.fx * x / z + IDEAL.cx, IDEAL.fy * y / z + IDEAL.cy
    r = IDEAL.fx * FRUIT.radius / z
    x0, y0, x1, y1 = label.box
    # PyBullet's sphere is a low polygon: its outline lies within 6 % inside the true disc
    assert (x0 + x1) / 2 == pytest.approx(u, abs=1.0)
    assert (y0 + y1) / 2 == pytest.approx(v, abs=1.0)
    assert (x1 - x0) / 2 == pytest.approx(r, rel=0.07, abs=1.0)
    assert 0.85 < label.visible <= 1.0 and not label.ignore
    assert label.centre_in_camera == pytest.approx((x, y, z), abs=1e-9)


def test_a_fruit_behind_a_leaf_is_an_ignore_region_or_gone() -> None:
    world = one_tree_world(fruits=[FRUIT])
    half = world.trees[0].model_copy(update={"foliage": [
        Leaf(center=(2.0 + 0.06, -1.0, 1.3), radius=0.06)]})  # covers the fruit's right half
    full = world.trees[0].model_copy(update={"foliage": [
        Leaf(center=(2.0, -1.05, 1.3), radius=0.09)]})
    seen = {}
    for name, tree in (("half", half), ("full", full)):
        scene = _scene(world.model_copy(update={"trees": [tree]}))
        try:
            seen[name] = scene.view(LOOK_AT_FRUIT).labels
        finally:
            scene.close()
    (label,) = seen["half"]
    assert 0.25 < label.visible < 0.75 and not label.ignore
    assert seen["full"] == [] or all(label.ignore for label in seen["full"])


def test_worlds_of_other_seeds_look_different_from_the_same_place() -> None:
    images = []
    for seed in (0, 1):
        scene = _scene(one_tree_world(fruits=[FRUIT]).model_copy(update={"seed": seed}))
        try:
            view = scene.view(LOOK_AT_FRUIT)
        finally:
            scene.close()
        images.append(view.rgb.astype(float))
        box = view.labels[0].box
    assert np.abs(images[0] - images[1]).mean() > 10
    x0, y0, x1, y1 = (int(v) for v in box)
    cx, cy = (x0 + x1) // 2, (y0 + y1) // 2
    centre = [image[cy - 3:cy + 3, cx - 3:cx + 3].mean(axis=(0, 1)) for image in images]
    assert np.abs(centre[0] - centre[1]).max() > 8  # the fruit itself looks different


def test_views_look_at_the_canopies_from_the_lane(tmp_path) -> None:
    world = generate_world(3)
    poses = camera_poses(world, 30, np.random.default_rng(0))
    for pose in poses:
        forward = pose.rotation.apply((0.0, 0.0, 1.0))
        assert forward[1] > 0.5 and 0.3 <= pose.translation[2] <= 2.4
    summary = write_split(tmp_path, [3], 4)
    assert summary["images"] == 4 and summary["boxes"] > 0
    lines = [line.split() for f in (tmp_path / "labels").glob("*.txt")
             for line in f.read_text().splitlines()]
    values = np.array([[float(v) for v in line[1:]] for line in lines])
    assert {line[0] for line in lines} == {"0"}
    assert ((values > 0) & (values <= 1)).all()
    assert len(list((tmp_path / "images").glob("*.jpg"))) == 4
    # the ignore regions beside the labels, one file per image even when it has none
    stems = sorted(f.stem for f in (tmp_path / "images").glob("*.jpg"))
    assert sorted(f.stem for f in (tmp_path / "ignore").glob("*.txt")) == stems
    hidden = [line.split() for f in (tmp_path / "ignore").glob("*.txt")
              for line in f.read_text().splitlines()]
    assert len(hidden) == summary["ignored"] and all(len(line) == 5 for line in hidden)
